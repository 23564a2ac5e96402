/*
 * search: drive a CMA-ES search from outside (ask/tell). The library proposes a batch of
 * height maps; this program measures each in a tunnel of its own (it could as well send
 * them to other machines) and tells the metrics back. Halfway it saves a checkpoint, loads
 * it into a second search and finishes both: the two must end with the same best design,
 * else the program exits with 1.
 *
 *   search checkpoint_path [evaluations] [particles] [nx]
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

/* Measures the asked batch design by design and tells the metrics. Returns the number of
 * designs told (0 when the search is finished) or -1 on failure. */
static int step(AeroSearch *search, const AeroModel *model, size_t columns) {
    AeroSearchBatch batch;
    AeroTunnel *tunnel = NULL;
    AeroMetrics *metrics = NULL;
    float *heights = NULL;
    uint32_t count = 0, k;
    int told = -1;

    CHECK(aero_search_ask(search, NULL, 0, &count));
    if (count == 0) {
        return 0;
    }
    heights = (float *)malloc(sizeof(float) * columns * count);
    metrics = (AeroMetrics *)malloc(sizeof(AeroMetrics) * count);
    if (heights == NULL || metrics == NULL) {
        fprintf(stderr, "out of memory\n");
        goto done;
    }
    CHECK(aero_search_ask(search, heights, columns * count, &count));
    CHECK(aero_search_batch(search, &batch));
    for (k = 0; k < count; k++) {
        CHECK(aero_tunnel_new(model, &batch.tunnel, &tunnel));
        CHECK(aero_tunnel_reserve_height(tunnel, batch.domain_height));
        CHECK(aero_tunnel_set_heights(tunnel, heights + k * columns, columns));
        CHECK(aero_tunnel_run(tunnel));
        CHECK(aero_metrics(tunnel, &metrics[k]));
        aero_tunnel_free(tunnel);
        tunnel = NULL;
    }
    /* A wrong count is refused and leaves the batch asked. */
    if (aero_search_tell(search, metrics, count - 1) != AERO_ERROR_INVALID_ARGUMENT) {
        fprintf(stderr, "a short tell was accepted\n");
        goto done;
    }
    CHECK(aero_search_tell(search, metrics, count));
    told = (int)count;
done:
    aero_tunnel_free(tunnel);
    free(metrics);
    free(heights);
    return told;
}

static int finish(AeroSearch *search, const AeroModel *model, size_t columns) {
    int told;
    while ((told = step(search, model, columns)) > 0) {
    }
    return told;
}

int main(int argc, char **argv) {
    AeroModel *model = NULL;
    AeroSearch *search = NULL, *resumed = NULL;
    AeroSearchDef def = aero_search_def_default();
    AeroSearchProgress progress;
    AeroSearchBest best, best_resumed;
    float *heights = NULL, *heights_resumed = NULL;
    uint32_t nx = 0, ny = 0;
    float voxel = 0.0f;
    size_t columns;
    int batch, result = 1;
    const char *checkpoint = argc > 1 ? argv[1] : "search.ckpt";

    def.method = AERO_SEARCH_CMAES;
    def.evaluations = argc > 2 ? strtoull(argv[2], NULL, 10) : 120u;
    def.seed = 7;
    def.env.grid_x = 4;
    def.env.grid_y = 2;
    def.env.tunnel.particles = argc > 3 ? (uint32_t)strtoul(argv[3], NULL, 10) : 4000u;
    def.env.tunnel.bursts = 2;

    CHECK(aero_model_preset("f1", argc > 4 ? (uint32_t)strtoul(argv[4], NULL, 10) : 32u,
                            &model));
    CHECK(aero_model_dims(model, &nx, &ny, &voxel));
    columns = (size_t)nx * ny;
    heights = (float *)malloc(sizeof(float) * columns);
    heights_resumed = (float *)malloc(sizeof(float) * columns);
    if (heights == NULL || heights_resumed == NULL) {
        fprintf(stderr, "out of memory\n");
        goto done;
    }

    CHECK(aero_search_new(&def, model, &search));
    for (batch = 0; batch < 3; batch++) {
        if (step(search, model, columns) < 0) {
            goto done;
        }
    }
    CHECK(aero_search_save(search, checkpoint));
    CHECK(aero_search_load(&def, model, checkpoint, &resumed));

    if (finish(search, model, columns) < 0 || finish(resumed, model, columns) < 0) {
        goto done;
    }
    CHECK(aero_search_progress(search, &progress));
    CHECK(aero_search_best(search, heights, columns, &best));
    CHECK(aero_search_best(resumed, heights_resumed, columns, &best_resumed));
    printf("%llu of %llu evaluations in %llu batches, best improvement %.4f "
           "(drag x %.3f, KE x %.3f, VCC x %.3f)\n",
           (unsigned long long)progress.evaluations, (unsigned long long)progress.budget,
           (unsigned long long)progress.batches, best.improvement, best.drag_ratio,
           best.kinetic_energy_ratio, best.collision_count_ratio);
    if (!progress.finished || progress.evaluations > progress.budget) {
        fprintf(stderr, "the search did not use its budget as it should\n");
        goto done;
    }
    if (best.improvement != best_resumed.improvement ||
        memcmp(heights, heights_resumed, sizeof(float) * columns) != 0) {
        fprintf(stderr, "the search resumed from its checkpoint ended elsewhere (%.6f vs %.6f)\n",
                best.improvement, best_resumed.improvement);
        goto done;
    }
    printf("resumed from the checkpoint: same best design\n");
    result = 0;
done:
    aero_search_free(resumed);
    aero_search_free(search);
    aero_model_free(model);
    free(heights_resumed);
    free(heights);
    return result;
}
