/*
 * Hostile use of the C ABI that once killed or corrupted the host: nested and cross-thread
 * calls on a trainer from its own progress callback (including freeing it there), calls on
 * an environment or a policy from a second thread while the first one's call runs, a tunnel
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

/* ---- one call at a time on an environment or a policy ---- */

/* A second thread calls into a handle the main thread keeps busy: a read (sizes) and a
 * change (a step or act that would fail on its arguments, so a call that gets in changes
 * nothing). Each must return AERO_ERROR_BUSY while the main thread's call runs, with a
 * message naming the function, and write nothing. */
struct contender {
    pthread_mutex_t lock;
    AeroEnv *env;
    AeroPolicy *policy;
    int done;                 /* the main thread's calls are over */
    int read_busy, change_busy;
    int unexpected;           /* statuses other than the expected ones */
    int written;              /* a busy call wrote its output */
    char message[256];        /* aero_last_error() of the first busy change */
};

static int locked_get(struct contender *c, const int *flag) {
    int value;
    pthread_mutex_lock(&c->lock);
    value = *flag;
    pthread_mutex_unlock(&c->lock);
    return value;
}

static void locked_set(struct contender *c, int *flag) {
    pthread_mutex_lock(&c->lock);
    *flag = 1;
    pthread_mutex_unlock(&c->lock);
}

static int both_seen(struct contender *c) {
    return locked_get(c, &c->read_busy) && locked_get(c, &c->change_busy);
}

static void *contend(void *arg) {
    struct contender *c = (struct contender *)arg;
    while (!locked_get(c, &c->done) && !both_seen(c)) {
        uint32_t obs = 7, act = 7;
        float wrong[1] = {0.0f}, out[1] = {42.0f}, reward = 42.0f;
        uint32_t end = 42;
        AeroStatus read, change;
        read = c->env ? aero_env_sizes(c->env, &obs, &act) : aero_policy_sizes(c->policy, &obs, &act);
        if (read == AERO_ERROR_BUSY) {
            if (obs != 7 || act != 7) c->written = 1;
            locked_set(c, &c->read_busy);
        } else if (read != AERO_OK) {
            c->unexpected++;
        }
        /* One float is never a whole action (or observation row): refused if it gets in. */
        change = c->env ? aero_env_step(c->env, wrong, 1, out, 1, &reward, &end)
                        : aero_policy_act(c->policy, wrong, 1, out, 1);
        if (change == AERO_ERROR_BUSY) {
            if (out[0] != 42.0f || reward != 42.0f || end != 42) c->written = 1;
            if (!locked_get(c, &c->change_busy)) {
                snprintf(c->message, sizeof c->message, "%s", aero_last_error());
            }
            locked_set(c, &c->change_busy);
        } else if (change != AERO_ERROR_INVALID_ARGUMENT && change != AERO_ERROR_BUFFER_TOO_SMALL) {
            c->unexpected++;
        }
    }
    return NULL;
}

static void check_contender(const char *handle, const char *function, struct contender *c) {
    char what[128];
    snprintf(what, sizeof what, "a read of a busy %s from another thread", handle);
    expect(what, c->read_busy ? AERO_ERROR_BUSY : AERO_OK, AERO_ERROR_BUSY);
    snprintf(what, sizeof what, "a change of a busy %s from another thread", handle);
    expect(what, c->change_busy ? AERO_ERROR_BUSY : AERO_OK, AERO_ERROR_BUSY);
    if (c->change_busy && (strncmp(c->message, function, strlen(function)) != 0 ||
                           strstr(c->message, "in use") == NULL)) {
        printf("FAIL the busy message does not name %s: \"%s\"\n", function, c->message);
        failures++;
    }
    if (c->written) {
        printf("FAIL a busy call on the %s wrote its output\n", handle);
        failures++;
    }
    if (c->unexpected) {
        printf("FAIL %d unexpected statuses on the %s\n", c->unexpected, handle);
        failures++;
    }
}

static AeroStatus small_env(const AeroModel *model, AeroEnv **out) {
    AeroEnvDef def = aero_env_def_default();
    def.grid_x = 4;
    def.grid_y = 2;
    def.time_horizon = 8;
    def.tunnel.particles = 512;
    def.tunnel.bursts = 1;
    return aero_env_new(model, &def, out);
}

/* Step `env` (reset every 8 steps) `steps` times with actions from the step index,
 * retrying a call that finds the env busy (it changed nothing); with `c`, until `c` has
 * seen both kinds of busy call. Returns the steps taken, or -1 on an unexpected status. */
static int drive_env(AeroEnv *env, int steps, struct contender *c) {
    float obs[64], action[8], reward;
    uint32_t end;
    int t = 0;
    while (t < steps && !(c && both_seen(c))) {
        AeroStatus status;
        int k;
        for (k = 0; k < 8; k++) action[k] = (float)((t * 3 + k) % 5 - 2) / 2.0f;
        status = t % 8 == 0 ? aero_env_reset(env, 5, obs, 64)
                            : aero_env_step(env, action, 8, obs, 64, &reward, &end);
        if (status == AERO_ERROR_BUSY && c) continue;
        if (status != AERO_OK) {
            printf("FAIL step %d of the driven env: %s\n", t, aero_last_error());
            failures++;
            return -1;
        }
        t++;
    }
    return t;
}

static void one_call_at_a_time(const AeroModel *model) {
    struct contender c;
    pthread_t thread;
    AeroEnv *env = NULL, *replica = NULL;
    AeroTrainer *trainer = NULL;
    AeroPolicy *policy = NULL;
    float heights[4096], replica_heights[4096];
    int steps;
    uint32_t obs_size = 0, act_size = 0;

    memset(heights, 0, sizeof heights);
    memset(replica_heights, 0, sizeof replica_heights);
    memset(&c, 0, sizeof c);
    pthread_mutex_init(&c.lock, NULL);
    expect("env for two threads", small_env(model, &env), AERO_OK);
    if (env == NULL) return;
    c.env = env;
    if (pthread_create(&thread, NULL, contend, &c) != 0) return;
    steps = drive_env(env, 4000, &c);
    locked_set(&c, &c.done);
    pthread_join(thread, NULL);
    check_contender("env", "aero_env_step", &c);
    /* The calls refused as busy changed nothing: the env is where a lone env would be. */
    expect("replica env", small_env(model, &replica), AERO_OK);
    if (replica != NULL && steps > 0 && drive_env(replica, steps, NULL) == steps) {
        expect("heights of the driven env", aero_env_heights(env, heights, 4096), AERO_OK);
        expect("heights of the replica", aero_env_heights(replica, replica_heights, 4096), AERO_OK);
        if (memcmp(heights, replica_heights, sizeof heights) != 0) {
            printf("FAIL the env driven beside busy calls differs from a lone env\n");
            failures++;
        }
    }
    aero_env_free(replica);
    aero_env_free(env);

    memset(&c, 0, sizeof c);
    pthread_mutex_init(&c.lock, NULL);
    expect("trainer for a policy", new_trainer(model, &trainer), AERO_OK);
    if (trainer == NULL) return;
    expect("policy for two threads", aero_trainer_policy(trainer, &policy), AERO_OK);
    aero_trainer_free(trainer);
    if (policy == NULL) return;
    c.policy = policy;
    /* The sizes are read before the other thread starts, which would otherwise race this
     * call and make it the busy one. */
    expect("policy sizes", aero_policy_sizes(policy, &obs_size, &act_size), AERO_OK);
    if (pthread_create(&thread, NULL, contend, &c) == 0) {
        enum { ROWS = 2048 };
        float *obs, *actions;
        int round;
        obs = (float *)calloc((size_t)ROWS * obs_size, sizeof *obs);
        actions = (float *)calloc((size_t)ROWS * act_size, sizeof *actions);
        for (round = 0; obs && actions && round < 20000 && !both_seen(&c); round++) {
            AeroStatus status = aero_policy_act(policy, obs, (size_t)ROWS * obs_size, actions,
                                                (size_t)ROWS * act_size);
            if (status != AERO_OK && status != AERO_ERROR_BUSY) {
                printf("FAIL aero_policy_act beside another thread: %s\n", aero_last_error());
                failures++;
                break;
            }
        }
        locked_set(&c, &c.done);
        pthread_join(thread, NULL);
        free(obs);
        free(actions);
        check_contender("policy", "aero_policy_act", &c);
    }
    aero_policy_free(policy);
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
    one_call_at_a_time(model);
    cancellation(model);
    limits(model);
    writers(model);
    aero_model_free(model);
    printf("hardening: %d failures\n", failures);
    return failures == 0 ? 0 : 1;
}
