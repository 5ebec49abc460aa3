/* A tiny fork-join pool with a spinning barrier: the wavefront needs one barrier per shell,
 * hundreds per build, so a futex round trip per shell would cost more than the shell. */
#include <stdatomic.h>
#include <stdlib.h>

#include "rv_common.h"

struct rv_barrier {
    atomic_int count;
    atomic_int phase;
    int n;
};

void rv_barrier_wait(rv_barrier *b)
{
    int phase = atomic_load_explicit(&b->phase, memory_order_acquire);
    if (atomic_fetch_add_explicit(&b->count, 1, memory_order_acq_rel) == b->n - 1) {
        atomic_store_explicit(&b->count, 0, memory_order_relaxed);
        atomic_store_explicit(&b->phase, phase + 1, memory_order_release);
        return;
    }
    unsigned spins = 0;
    while (atomic_load_explicit(&b->phase, memory_order_acquire) == phase) {
        if (++spins > 2000u) rv_yield();
    }
}

typedef struct {
    rv_job *job;
    rv_task fn;
    void *arg;
    rv_barrier *bar;
    atomic_int *go;            /* 0: wait, 1: run, -1: thread creation failed, leave */
    int tid, nth;
} rv_worker;

static void rv_worker_main(void *p)
{
    rv_worker *w = p;
    int go;
    while ((go = atomic_load_explicit(w->go, memory_order_acquire)) == 0) rv_yield();
    if (go > 0) w->fn(w->job, w->tid, w->nth, w->bar, w->arg);
}

int rv_parallel(rv_job *job, int nth, rv_task fn, void *arg)
{
    if (nth < 1) nth = 1;
    rv_barrier bar;
    atomic_init(&bar.count, 0);
    atomic_init(&bar.phase, 0);
    bar.n = nth;
    rv_worker *ws = calloc((size_t)nth, sizeof *ws);
    rv_thread *th = calloc((size_t)nth, sizeof *th);
    if (!ws || !th) {
        free(ws);
        free(th);
        return -1;
    }
    atomic_int go;
    atomic_init(&go, 0);
    int started = 1;
    for (int t = 0; t < nth; t++) ws[t] = (rv_worker){job, fn, arg, &bar, &go, t, nth};
    for (int t = 1; t < nth; t++) {
        if (rv_thread_start(&th[t], rv_worker_main, &ws[t]) != 0) break;
        started++;
    }
    if (started < nth) {
        /* Fewer threads than asked for: send the started ones home and work alone. */
        atomic_store_explicit(&go, -1, memory_order_release);
        for (int t = 1; t < started; t++) rv_thread_join(&th[t]);
        free(ws);
        free(th);
        bar.n = 1;
        fn(job, 0, 1, &bar, arg);
        return 0;
    }
    atomic_store_explicit(&go, 1, memory_order_release);
    fn(job, 0, nth, &bar, arg);
    for (int t = 1; t < nth; t++) rv_thread_join(&th[t]);
    free(ws);
    free(th);
    return 0;
}
