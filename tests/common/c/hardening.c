/*
 * Hostile use of the C ABI that once killed or corrupted the host: nested and cross-thread
 * calls on a trainer from its own progress callback (including freeing it there), a tunnel
 * run cancelled from another thread, sizes that used to abort on allocation, non-finite
 * heights, and writes to a device node. Every check prints one line; the last line counts
 * the failures. Meant to run plain, under AddressSanitizer+UBSan and under valgrind.
 *
 *   hardening SCRATCH_DIR
 */
#define _POSIX_C_SOURCE 200809L
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "aero.h"

static int failures = 0;

static void expect(const char *what, AeroStatus got, AeroStatus want) {
    if (got == want) {
        printf("ok   %s: %s\n", what, aero_status_string(got));
    } else {
        printf("FAIL %s: got %s (%s), want %s\n", what, aero_status_string(got),
               aero_last_error(), aero_status_string(want));
        failures++;
    }
}

static char checkpoint_path[1024];

/* ---- re-entrancy: calls from inside the progress callback ---- */

struct nested {
    AeroTrainer *trainer;
    int mode; /* 0: nested train/load/read, 1: free, 2: train from another thread */
    int calls;
    AeroStatus nested_train, nested_load, read_heights, save, other_thread;
};

static void *train_from_other_thread(void *arg) {
    struct nested *n = (struct nested *)arg;
    n->other_thread = aero_trainer_train(n->trainer, 64, NULL, NULL);
    return NULL;
}

static int32_t progress(uint64_t step, double mean_reward, const AeroMetrics *metrics,
                        void *user) {
    struct nested *n = (struct nested *)user;
    float heights[4096];
    (void)step;
    (void)mean_reward;
    (void)metrics;
    n->calls++;
    if (n->mode == 0) {
        n->nested_train = aero_trainer_train(n->trainer, 64, NULL, NULL);
        n->nested_load = aero_trainer_load_checkpoint(n->trainer, checkpoint_path);
        n->read_heights = aero_trainer_best_heights(n->trainer, heights, 4096);
        n->save = aero_trainer_save_checkpoint(n->trainer, checkpoint_path);
        return 1;
    }
    if (n->mode == 1) {
        aero_trainer_free(n->trainer); /* deferred until aero_trainer_train returns */
        return 0;
    }
    {
        pthread_t thread;
        if (pthread_create(&thread, NULL, train_from_other_thread, n) != 0) return 1;
        pthread_join(thread, NULL);
    }
    return 1;
}

static AeroStatus new_trainer(const AeroModel *model, AeroTrainer **out) {
    AeroEnvDef env = aero_env_def_default();
    AeroTrainerDef def;
    AeroStatus status;
    env.grid_x = 4;
    env.grid_y = 2;
    env.time_horizon = 4;
    env.tunnel.particles = 256;
    env.tunnel.bursts = 1;
    status = aero_trainer_def_preset("tuned", 64, &def);
    if (status != AERO_OK) return status;
    def.batch_size = 16;
    def.buffer_size = 16;
    def.hidden_units = 8;
    def.time_horizon = 4;
    def.envs = 2;
    return aero_trainer_new(model, &env, &def, out);
}

static void reentrancy(const AeroModel *model) {
    struct nested n;
    memset(&n, 0, sizeof n);
    expect("trainer for nested calls", new_trainer(model, &n.trainer), AERO_OK);
    if (n.trainer == NULL) return;
    expect("checkpoint before training", aero_trainer_save_checkpoint(n.trainer, checkpoint_path),
           AERO_OK);
    expect("outer train stopped by its callback", aero_trainer_train(n.trainer, 64, progress, &n),
           AERO_ERROR_CANCELLED);
    expect("nested aero_trainer_train", n.nested_train, AERO_ERROR_BUSY);
    expect("nested aero_trainer_load_checkpoint", n.nested_load, AERO_ERROR_BUSY);
    expect("nested aero_trainer_best_heights (a read)", n.read_heights, AERO_OK);
    expect("nested aero_trainer_save_checkpoint (a read)", n.save, AERO_OK);
    expect("train after the nested calls", aero_trainer_train(n.trainer, 16, NULL, NULL), AERO_OK);

    n.mode = 2;
    n.calls = 0;
    expect("outer train while another thread tries", aero_trainer_train(n.trainer, 64, progress, &n),
           AERO_ERROR_CANCELLED);
    expect("aero_trainer_train from another thread", n.other_thread, AERO_ERROR_BUSY);
    aero_trainer_free(n.trainer);

    memset(&n, 0, sizeof n);
    n.mode = 1;
    expect("trainer to free from its callback", new_trainer(model, &n.trainer), AERO_OK);
    if (n.trainer == NULL) return;
    /* Used to be a use-after-free: training went on with the freed trainer. */
    expect("train whose callback frees the trainer", aero_trainer_train(n.trainer, 64, progress, &n),
           AERO_ERROR_CANCELLED);
    if (n.calls != 1) {
        printf("FAIL the callback ran %d times after the free\n", n.calls);
        failures++;
    }
}

/* ---- cancellation from another thread ---- */

struct canceller {
    AeroTunnel *tunnel;
    AeroStatus status;
};

static void *cancel_soon(void *arg) {
    struct canceller *c = (struct canceller *)arg;
    struct timespec pause = {0, 50 * 1000 * 1000};
    nanosleep(&pause, NULL);
    c->status = aero_tunnel_cancel(c->tunnel);
    return NULL;
}

static void cancellation(const AeroModel *model) {
    AeroTunnelDef def = aero_tunnel_def_default();
    AeroTunnel *tunnel = NULL;
    struct canceller c;
    pthread_t thread;
    int not_a_tunnel = 0;
    def.particles = AERO_MAX_PARTICLES; /* minutes of work unless cancelled */
    def.bursts = 64;
    expect("long tunnel", aero_tunnel_new(model, &def, &tunnel), AERO_OK);
    if (tunnel == NULL) return;
    c.tunnel = tunnel;
    c.status = AERO_ERROR_PANIC;
    if (pthread_create(&thread, NULL, cancel_soon, &c) != 0) return;
    expect("aero_tunnel_run cancelled from another thread", aero_tunnel_run(tunnel),
           AERO_ERROR_CANCELLED);
    pthread_join(thread, NULL);
    expect("aero_tunnel_cancel", c.status, AERO_OK);
    aero_tunnel_free(tunnel);

    tunnel = NULL;
    def.particles = 512;
    def.bursts = 1;
    expect("short tunnel", aero_tunnel_new(model, &def, &tunnel), AERO_OK);
    expect("cancel before a run", aero_tunnel_cancel(tunnel), AERO_OK);
    expect("the next run stops at once", aero_tunnel_run(tunnel), AERO_ERROR_CANCELLED);
    expect("the run after that works", aero_tunnel_run(tunnel), AERO_OK);
    aero_tunnel_free(tunnel);
    expect("cancel of a pointer that is no tunnel",
           aero_tunnel_cancel((const AeroTunnel *)(const void *)&not_a_tunnel),
           AERO_ERROR_INVALID_ARGUMENT);
    expect("cancel of NULL", aero_tunnel_cancel(NULL), AERO_ERROR_NULL_POINTER);
}

/* ---- sizes and values that used to abort or return nonsense ---- */

static void limits(const AeroModel *model) {
    AeroTunnelDef def = aero_tunnel_def_default();
    AeroTunnel *tunnel = NULL;
    float heights[4096];
    uint32_t nx = 0, ny = 0;
    float voxel = 0.0f;

    def.particles = 1;
    def.bursts = UINT32_MAX; /* used to abort in aero_tunnel_run (343 GB) */
    expect("bursts = UINT32_MAX", aero_tunnel_new(model, &def, &tunnel), AERO_ERROR_INVALID_ARGUMENT);
    def = aero_tunnel_def_default();
    def.solver = AERO_SOLVER_COLLISIONAL;
    def.particles = UINT32_MAX; /* used to abort in aero_tunnel_step */
    expect("collisional particles = UINT32_MAX", aero_tunnel_new(model, &def, &tunnel),
           AERO_ERROR_INVALID_ARGUMENT);
    def = aero_tunnel_def_default();
    def.particle_radius = 10.0f;
    expect("particle_radius = 10 m", aero_tunnel_new(model, &def, &tunnel),
           AERO_ERROR_INVALID_ARGUMENT);

    def = aero_tunnel_def_default();
    def.particles = 256;
    def.bursts = 1;
    expect("small tunnel", aero_tunnel_new(model, &def, &tunnel), AERO_OK);
    if (tunnel == NULL) return;
    expect("reserve_height(1e300)", aero_tunnel_reserve_height(tunnel, 1e300),
           AERO_ERROR_INVALID_ARGUMENT);
    expect("model dims", aero_model_dims(model, &nx, &ny, &voxel), AERO_OK);
    expect("model heights", aero_model_heights(model, heights, 4096), AERO_OK);
    heights[0] = 3e38f;
    expect("a height of 3e38 m", aero_tunnel_set_heights(tunnel, heights, (size_t)nx * ny),
           AERO_ERROR_INVALID_ARGUMENT);
    expect("the tunnel still runs", aero_tunnel_run(tunnel), AERO_OK);
    aero_tunnel_free(tunnel);
}

/* ---- writers and device nodes ---- */

static void writers(const AeroModel *model) {
    AeroTrainer *trainer = NULL;
    AeroPolicy *policy = NULL;
    expect("trainer for writing", new_trainer(model, &trainer), AERO_OK);
    if (trainer == NULL) return;
    expect("policy snapshot", aero_trainer_policy(trainer, &policy), AERO_OK);
    expect("aero_policy_save to /dev/null", aero_policy_save(policy, "/dev/null"), AERO_ERROR_IO);
    expect("aero_policy_export_onnx to /dev/null", aero_policy_export_onnx(policy, "/dev/null"),
           AERO_ERROR_IO);
    expect("aero_trainer_save_checkpoint to /dev/null",
           aero_trainer_save_checkpoint(trainer, "/dev/null"), AERO_ERROR_IO);
    aero_policy_free(policy);
    aero_trainer_free(trainer);
}

int main(int argc, char **argv) {
    AeroModel *model = NULL;
    if (argc < 2) {
        fprintf(stderr, "usage: %s SCRATCH_DIR\n", argv[0]);
        return 2;
    }
    snprintf(checkpoint_path, sizeof checkpoint_path, "%s/nested.ckpt", argv[1]);
    expect("model", aero_model_preset("f1", 16, &model), AERO_OK);
    if (model == NULL) return 1;
    reentrancy(model);
    cancellation(model);
    limits(model);
    writers(model);
    aero_model_free(model);
    printf("hardening: %d failures\n", failures);
    return failures == 0 ? 0 : 1;
}
