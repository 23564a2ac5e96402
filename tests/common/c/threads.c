/*
 * One read-only AeroModel shared by tunnels on several threads at once. Each thread makes
 * its own tunnel from the shared model, runs it, and must get metrics bit-identical to a
 * reference run of the same seed made on the main thread beforehand (determinism for any
 * thread count: half the tunnels use the shared worker pool, half a private one-thread pool).
 * Meant to run under ThreadSanitizer and AddressSanitizer.
 *
 *   threads [threads] [particles]
 */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "aero.h"

#define MAX_THREADS 16
#define SEEDS 2
#define NX 20
#define NY 8

struct job {
    const AeroModel *model; /* shared by every thread */
    AeroTunnelDef def;
    AeroMetrics metrics;
    float heat[NX * NY];
    AeroStatus status;
    char error[256];
};

static AeroStatus evaluate(const AeroModel *model, const AeroTunnelDef *def,
                           AeroMetrics *metrics, float *heat, char *error, size_t error_len) {
    AeroTunnel *tunnel = NULL;
    AeroStatus status = aero_tunnel_new(model, def, &tunnel);
    if (status == AERO_OK) status = aero_tunnel_run(tunnel);
    if (status == AERO_OK) status = aero_metrics(tunnel, metrics);
    if (status == AERO_OK) status = aero_tunnel_heatmap(tunnel, heat, NX * NY);
    if (status != AERO_OK) snprintf(error, error_len, "%s", aero_last_error());
    aero_tunnel_free(tunnel);
    return status;
}

static void *worker(void *arg) {
    struct job *job = (struct job *)arg;
    uint32_t nx = 0, ny = 0;
    float voxel = 0.0f;
    /* Reading the shared model concurrently is allowed. */
    job->status = aero_model_dims(job->model, &nx, &ny, &voxel);
    if (job->status == AERO_OK && (nx != NX || ny != NY)) job->status = AERO_ERROR_PANIC;
    if (job->status == AERO_OK) {
        job->status = evaluate(job->model, &job->def, &job->metrics, job->heat, job->error,
                               sizeof job->error);
    }
    return NULL;
}

int main(int argc, char **argv) {
    int threads = argc > 1 ? atoi(argv[1]) : 8;
    uint32_t particles = argc > 2 ? (uint32_t)strtoul(argv[2], NULL, 10) : 4000u;
    float heights[NX * NY];
    AeroModel *model = NULL;
    AeroMetrics reference[SEEDS];
    static float reference_heat[SEEDS][NX * NY];
    struct job jobs[MAX_THREADS];
    pthread_t ids[MAX_THREADS];
    char error[256] = "";
    int k, failures = 0;

    if (threads < 1 || threads > MAX_THREADS) {
        fprintf(stderr, "threads must be within 1..%d\n", MAX_THREADS);
        return 2;
    }
    for (k = 0; k < NX * NY; k++) {
        int i = k % NX, j = k / NX;
        heights[k] = (i >= 3 && i < 17 && j >= 2 && j < 6) ? 0.1f * (float)(1 + (i + j) % 5) : 0.0f;
    }
    if (aero_model_from_heights(heights, NX, NY, 0.1f, &model) != AERO_OK) {
        fprintf(stderr, "model: %s\n", aero_last_error());
        return 1;
    }
    for (k = 0; k < SEEDS; k++) {
        AeroTunnelDef def = aero_tunnel_def_default();
        def.particles = particles;
        def.bursts = 2;
        def.seed = 100u + (uint64_t)k;
        if (evaluate(model, &def, &reference[k], reference_heat[k], error, sizeof error) !=
            AERO_OK) {
            fprintf(stderr, "reference run: %s\n", error);
            aero_model_free(model);
            return 1;
        }
    }
    for (k = 0; k < threads; k++) {
        memset(&jobs[k], 0, sizeof jobs[k]);
        jobs[k].model = model;
        jobs[k].def = aero_tunnel_def_default();
        jobs[k].def.particles = particles;
        jobs[k].def.bursts = 2;
        jobs[k].def.seed = 100u + (uint64_t)(k % SEEDS);
        jobs[k].def.threads = (uint32_t)(k / SEEDS % 2); /* 0 = shared pool, 1 = own pool */
        if (pthread_create(&ids[k], NULL, worker, &jobs[k]) != 0) {
            fprintf(stderr, "pthread_create failed\n");
            return 1;
        }
    }
    for (k = 0; k < threads; k++) pthread_join(ids[k], NULL);

    for (k = 0; k < threads; k++) {
        const AeroMetrics *want = &reference[k % SEEDS];
        if (jobs[k].status != AERO_OK) {
            printf("thread %d failed: %s: %s\n", k, aero_status_string(jobs[k].status),
                   jobs[k].error);
            failures++;
        } else if (memcmp(&jobs[k].metrics, want, sizeof *want) != 0 ||
                   memcmp(jobs[k].heat, reference_heat[k % SEEDS], sizeof jobs[k].heat) != 0) {
            printf("thread %d: drag %.17g differs from the reference %.17g\n", k,
                   jobs[k].metrics.drag_force, want->drag_force);
            failures++;
        }
    }
    if (!(reference[0].drag_force > 0.0) || reference[0].drag_force == reference[1].drag_force) {
        printf("expected positive drag that differs between seeds: %.17g %.17g\n",
               reference[0].drag_force, reference[1].drag_force);
        failures++;
    }
    aero_model_free(model);
    printf("%d threads shared one model: %d failures\n", threads, failures);
    return failures == 0 ? 0 : 1;
}
