/* Compiler and OS specifics of the core, in one place: vector types and shuffles (GCC, clang),
 * forced inlining, the CPU level the kernels run at, threads and locks (pthreads,
 * Win32), aligned memory and the processor count.  Everything else is plain C11. */
#ifndef RV_PLATFORM_H
#define RV_PLATFORM_H

#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#if !defined(__GNUC__)
#error "the core needs GCC or clang (vector extensions); MSVC is not supported, use clang-cl or zig cc"
#endif

#define RV_AI static inline __attribute__((always_inline))

/* Generic vectors: the compiler maps them to SSE/AVX on x86-64 and to NEON pairs on arm64. */
typedef float rv_v4 __attribute__((vector_size(16)));
typedef float rv_v8 __attribute__((vector_size(32)));
typedef int32_t rv_i8 __attribute__((vector_size(32)));

/* Lanes of a and b (0-7 a, 8-15 b) by constant indices. */
#if defined(__clang__)
#define RV_SHUFFLE8(a, b, ...) __builtin_shufflevector((a), (b), __VA_ARGS__)
#else
#define RV_SHUFFLE8(a, b, ...) __builtin_shuffle((a), (b), (rv_i8){__VA_ARGS__})
#endif

/* Two four-float vectors as one of eight (a's lanes first). */
#if defined(__clang__) || __GNUC__ >= 12
#define RV_HAVE_CONCAT4 1
#define RV_CONCAT4(a, b) __builtin_shufflevector((a), (b), 0, 1, 2, 3, 4, 5, 6, 7)
#endif

/* Lanes of y by run-time indices (each 0-7). */
#if defined(__clang__) && defined(__AVX2__)
#include <immintrin.h>
RV_AI rv_v8 rv_permute8(rv_v8 y, rv_i8 idx)
{
    return (rv_v8)_mm256_permutevar8x32_ps((__m256)y, (__m256i)idx);
}
#elif defined(__clang__)
RV_AI rv_v8 rv_permute8(rv_v8 y, rv_i8 idx)
{
    rv_v8 r;
    for (int p = 0; p < 8; p++) r[p] = y[idx[p] & 7];
    return r;
}
#else
#define rv_permute8(y, idx) __builtin_shuffle((y), (idx))
#endif

/* ---- CPU levels ----------------------------------------------------------------------------
 * The hot loops (rv_batch.c, rv_row.c, rv_cubic.c, rv_subrow.c) are compiled once per level on
 * x86-64 (build_config.py: baseline, x86-64-v3 = AVX2 + FMA, x86-64-v4 = AVX-512) with the level's
 * suffix on their names; rv_isa_init() picks one when the module loads, and RV_PICK calls it.
 * Elsewhere (arm64: NEON is always there) there is one level, 0. */
enum { RV_ISA_BASE = 0, RV_ISA_V3 = 3, RV_ISA_V4 = 4 };

#if defined(__x86_64__) || defined(_M_X64)
#define RV_MULTI_ISA 1
#else
#define RV_MULTI_ISA 0
#endif

/* RV_ISA_LEVEL: the level this translation unit is compiled for (0 unless build_config.py says). */
#ifndef RV_ISA_LEVEL
#define RV_ISA_LEVEL 0
#endif
#define RV_CAT_(a, b) a##b
#define RV_CAT(a, b) RV_CAT_(a, b)
#if RV_ISA_LEVEL == 4
#define RV_ISA(f) RV_CAT(f, _v4)
#elif RV_ISA_LEVEL == 3
#define RV_ISA(f) RV_CAT(f, _v3)
#else
#define RV_ISA(f) RV_CAT(f, _v0)
#endif

extern int rv_isa;   /* the level in use, set by rv_isa_init() */

#if RV_MULTI_ISA
#define RV_LEVELS(ret, f, params) ret f##_v0 params; ret f##_v3 params; ret f##_v4 params
#define RV_PICK(f) (rv_isa >= RV_ISA_V4 ? f##_v4 : rv_isa >= RV_ISA_V3 ? f##_v3 : f##_v0)
#else
#define RV_LEVELS(ret, f, params) ret f##_v0 params
#define RV_PICK(f) f##_v0
#endif

/* The best level this CPU and OS support, lowered to the one named by the environment variable
 * RAYVOLUME_ISA ("v4", "v3", "v0"; for tests) when that is set; returns the level chosen. */
int rv_isa_init(void);
int rv_isa_supported(void);
const char *rv_isa_name(int level);

/* ---- threads, locks, memory ---------------------------------------------------------------- */
#if defined(_WIN32)
typedef struct { void *srw; } rv_mutex;            /* an SRWLOCK */
#define RV_MUTEX_INIT {NULL}
int rv_mutex_trylock(rv_mutex *m);                 /* 1: taken */
void rv_mutex_unlock(rv_mutex *m);
#else
#include <pthread.h>
typedef pthread_mutex_t rv_mutex;
#define RV_MUTEX_INIT PTHREAD_MUTEX_INITIALIZER
static inline int rv_mutex_trylock(rv_mutex *m) { return pthread_mutex_trylock(m) == 0; }
static inline void rv_mutex_unlock(rv_mutex *m) { pthread_mutex_unlock(m); }
#endif

typedef struct {
#if defined(_WIN32)
    void *handle;                                  /* a HANDLE */
#else
    pthread_t handle;
#endif
    void (*fn)(void *);
    void *arg;
} rv_thread;

/* Start fn(arg) on a new thread (t must live until rv_thread_join); 0 on success. */
int rv_thread_start(rv_thread *t, void (*fn)(void *), void *arg);
void rv_thread_join(rv_thread *t);
void rv_yield(void);
int rv_cpu_count(void);                            /* online processors, 1 to 256 */

/* align-byte aligned memory (align a power of two, size a multiple of it); rv_aligned_free
 * releases it (free() cannot on Windows). */
void *rv_aligned_alloc(size_t align, size_t size);
void rv_aligned_free(void *p);
/* Ask the OS for large pages on [p, p + size) where it has them (Linux); a hint only. */
void rv_hint_huge_pages(void *p, size_t size);

#endif
