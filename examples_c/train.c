/*
 * train: optimise a built-in car with PPO for a few updates, printing one progress line per
 * update, then export the policy as ONNX and report how the best design changed the car.
 *
 *   train policy.onnx [steps] [particles]
 *
 * Small on purpose (a 32-column F1, a 4 x 2 control grid, short episodes) so that it runs in
 * seconds; `aero train` is the full-size command.
 */
#include <stdio.h>
#include <stdlib.h>

#include "aero.h"

#define CHECK(call)                                                                      \
    do {                                                                                 \
        AeroStatus status_ = (call);                                                     \
        if (status_ != AERO_OK) {                                                        \
            fprintf(stderr, "%s: %s\n  %s\n", #call, aero_status_string(status_),        \
                    aero_last_error());                                                  \
            goto done;                                                                   \
        }                                                                                \
    } while (0)

static int32_t progress(uint64_t step, double mean_reward, const AeroMetrics *metrics,
                        void *user) {
    unsigned *updates = (unsigned *)user;
    *updates += 1;
    printf("update %u: %llu steps, mean reward %+.5f, drag %.2f N, KE %.1f J, VCC %.1f\n",
           *updates, (unsigned long long)step, mean_reward, metrics->drag_force,
           metrics->kinetic_energy, metrics->collision_count);
    return 0; /* non-zero would stop training after this update */
}

static double height_sum(const float *heights, size_t n) {
    double sum = 0.0;
    size_t k;
    for (k = 0; k < n; k++) {
        sum += heights[k];
    }
    return sum;
}

int main(int argc, char **argv) {
    AeroModel *model = NULL;
    AeroTrainer *trainer = NULL;
    AeroPolicy *policy = NULL;
    AeroEnvDef env_def = aero_env_def_default();
    AeroTrainerDef def;
    float *original = NULL, *best = NULL;
    uint32_t nx = 0, ny = 0;
    float voxel_size = 0.0f;
    unsigned updates = 0;
    unsigned long steps;
    int result = 1;
    size_t n;

    if (argc < 2) {
        fprintf(stderr, "usage: %s policy.onnx [steps] [particles]\n", argv[0]);
        return 2;
    }
    steps = argc > 2 ? strtoul(argv[2], NULL, 10) : 256;

    CHECK(aero_model_preset("f1", 32, &model));
    CHECK(aero_model_dims(model, &nx, &ny, &voxel_size));
    n = (size_t)nx * ny;
    original = (float *)malloc(n * sizeof *original);
    best = (float *)malloc(n * sizeof *best);
    if (original == NULL || best == NULL) {
        fprintf(stderr, "out of memory\n");
        goto done;
    }
    CHECK(aero_model_heights(model, original, n));

    env_def.grid_x = 4;
    env_def.grid_y = 2;
    env_def.time_horizon = 8;
    env_def.tunnel.particles = argc > 3 ? (uint32_t)strtoul(argv[3], NULL, 10) : 2000;
    env_def.tunnel.bursts = 1;

    /* The preset aero train uses, with buffers small enough for a short demo run. */
    CHECK(aero_trainer_def_preset("tuned", steps, &def));
    def.batch_size = 32;
    def.buffer_size = 64;
    def.hidden_units = 32;
    def.time_horizon = 8;
    def.envs = 2;

    CHECK(aero_trainer_new(model, &env_def, &def, &trainer));
    CHECK(aero_trainer_train(trainer, steps, progress, &updates));
    CHECK(aero_trainer_best_heights(trainer, best, n));
    CHECK(aero_trainer_policy(trainer, &policy));
    CHECK(aero_policy_export_onnx(policy, argv[1]));

    printf("%u updates; best design changes the height sum by %+.2f %%; policy in %s\n",
           updates, 100.0 * (height_sum(best, n) / height_sum(original, n) - 1.0), argv[1]);
    result = 0;

done:
    aero_policy_free(policy);
    aero_trainer_free(trainer);
    aero_model_free(model);
    free(original);
    free(best);
    return result;
}
