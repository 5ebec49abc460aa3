/* The OS side of rv_platform.h: threads, locks, memory, processor count, CPU level. */
#if defined(__linux__) && !defined(_GNU_SOURCE)
#define _GNU_SOURCE
#endif
#include "rv_platform.h"

#include <string.h>

#if defined(_WIN32)
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
#include <malloc.h>
#else
#include <sched.h>
#include <unistd.h>
#if defined(__linux__)
#include <sys/mman.h>
#endif
#if defined(__APPLE__)
#include <sys/sysctl.h>
#endif
#endif

#if RV_MULTI_ISA
#include <cpuid.h>
#endif

#if defined(_WIN32)
int rv_mutex_trylock(rv_mutex *m) { return TryAcquireSRWLockExclusive((PSRWLOCK)&m->srw) != 0; }
void rv_mutex_unlock(rv_mutex *m) { ReleaseSRWLockExclusive((PSRWLOCK)&m->srw); }

static DWORD WINAPI thread_main(LPVOID p)
{
    rv_thread *t = p;
    t->fn(t->arg);
    return 0;
}

int rv_thread_start(rv_thread *t, void (*fn)(void *), void *arg)
{
    t->fn = fn;
    t->arg = arg;
    t->handle = CreateThread(NULL, 0, thread_main, t, 0, NULL);
    return t->handle ? 0 : -1;
}

void rv_thread_join(rv_thread *t)
{
    WaitForSingleObject(t->handle, INFINITE);
    CloseHandle(t->handle);
}

void rv_yield(void) { SwitchToThread(); }

int rv_cpu_count(void)
{
    /* all processor groups: GetSystemInfo counts only the caller's (64 at most) */
    long n = (long)GetActiveProcessorCount(ALL_PROCESSOR_GROUPS);
    return n < 1 ? 1 : (n > 256 ? 256 : (int)n);
}

void *rv_aligned_alloc(size_t align, size_t size) { return _aligned_malloc(size, align); }
void rv_aligned_free(void *p) { _aligned_free(p); }
void rv_hint_huge_pages(void *p, size_t size) { (void)p; (void)size; }

#else
static void *thread_main(void *p)
{
    rv_thread *t = p;
    t->fn(t->arg);
    return NULL;
}

int rv_thread_start(rv_thread *t, void (*fn)(void *), void *arg)
{
    t->fn = fn;
    t->arg = arg;
    return pthread_create(&t->handle, NULL, thread_main, t) == 0 ? 0 : -1;
}

void rv_thread_join(rv_thread *t) { pthread_join(t->handle, NULL); }
void rv_yield(void) { sched_yield(); }

int rv_cpu_count(void)
{
    long n = 1;
#ifdef _SC_NPROCESSORS_ONLN
    n = sysconf(_SC_NPROCESSORS_ONLN);
#endif
    return n < 1 ? 1 : (n > 256 ? 256 : (int)n);
}

void *rv_aligned_alloc(size_t align, size_t size)
{
#if defined(__APPLE__)
    void *p = NULL;   /* (aligned_alloc needs macOS 10.15) */
    return posix_memalign(&p, align < sizeof(void *) ? sizeof(void *) : align, size) == 0 ? p : NULL;
#else
    return aligned_alloc(align, size);
#endif
}

void rv_aligned_free(void *p) { free(p); }

void rv_hint_huge_pages(void *p, size_t size)
{
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    if (p) madvise(p, size, MADV_HUGEPAGE);
#else
    (void)p;
    (void)size;
#endif
}
#endif

/* ---- CPU level ---- */
int rv_isa = RV_ISA_BASE;

const char *rv_isa_name(int level)
{
    return level >= RV_ISA_V4 ? "x86-64-v4" : level >= RV_ISA_V3 ? "x86-64-v3" :
           RV_MULTI_ISA ? "x86-64" : "baseline";
}

#if RV_MULTI_ISA
static unsigned long long xgetbv0(void)
{
    unsigned lo, hi;
    __asm__ volatile("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
    return ((unsigned long long)hi << 32) | lo;
}

#if defined(__APPLE__)
/* macOS grants the AVX-512 register state on first use, so XCR0 does not show it beforehand */
static int apple_has(const char *name)
{
    int v = 0;
    size_t n = sizeof v;
    return sysctlbyname(name, &v, &n, NULL, 0) == 0 && v;
}
#endif

int rv_isa_supported(void)
{
    unsigned a, b, c, d;
    if (!__get_cpuid(1, &a, &b, &c, &d)) return RV_ISA_BASE;
    int fma = c >> 12 & 1, movbe = c >> 22 & 1, osxsave = c >> 27 & 1, avx = c >> 28 & 1, f16c = c >> 29 & 1;
    if (!(fma && movbe && osxsave && avx && f16c)) return RV_ISA_BASE;
    unsigned long long xcr0 = xgetbv0();
    if ((xcr0 & 6) != 6) return RV_ISA_BASE;                 /* XMM and YMM state */
    unsigned ea, eb, ec, ed;
    if (!__get_cpuid(0x80000001, &ea, &eb, &ec, &ed) || !(ec >> 5 & 1)) return RV_ISA_BASE;   /* LZCNT */
    if (__get_cpuid_max(0, NULL) < 7) return RV_ISA_BASE;
    __cpuid_count(7, 0, a, b, c, d);
    int bmi1 = b >> 3 & 1, avx2 = b >> 5 & 1, bmi2 = b >> 8 & 1;
    if (!(bmi1 && avx2 && bmi2)) return RV_ISA_BASE;
    /* x86-64-v4: AVX-512 F, DQ, CD, BW, VL and the OS saving opmask and ZMM state */
    int avx512 = (b >> 16 & 1) && (b >> 17 & 1) && (b >> 28 & 1) && (b >> 30 & 1) && (b >> 31 & 1);
#if defined(__APPLE__)
    int zmm = apple_has("hw.optional.avx512f");
#else
    int zmm = (xcr0 & 0xe0) == 0xe0;
#endif
    return avx512 && zmm ? RV_ISA_V4 : RV_ISA_V3;
}
#else
int rv_isa_supported(void) { return RV_ISA_BASE; }
#endif

int rv_isa_init(void)
{
    int level = rv_isa_supported();
    const char *want = getenv("RAYVOLUME_ISA");
    if (want && *want) {
        int w = !strcmp(want, "v4") ? RV_ISA_V4 : !strcmp(want, "v3") ? RV_ISA_V3 :
                !strcmp(want, "v0") ? RV_ISA_BASE : level;
        if (w < level) level = w;
    }
    rv_isa = level;
    return level;
}
