/*
 * custom_heights: build a car from your own height array, measure it, edit the heights and
 * measure again.
 *
 *   custom_heights [particles] [bursts]
 *
 * The car is a box 2.4 m long, 0.8 m wide and 1 m tall on a 0.1 m grid. The edit slopes
 * its blunt front into a 45-degree ramp. On the smooth surface the drag of a face falls with
 * the square of the sine of its angle to the flow, so the ramp must cut the drag; the
 * program exits with 1 if it does not.
 */
#include <stdio.h>
#include <stdlib.h>

#include "aero.h"

#define NX 32
#define NY 12
#define VOXEL 0.1f

#define CHECK(call)                                                                      \
    do {                                                                                 \
        AeroStatus status_ = (call);                                                     \
        if (status_ != AERO_OK) {                                                        \
            fprintf(stderr, "%s: %s\n  %s\n", #call, aero_status_string(status_),        \
                    aero_last_error());                                                  \
            goto done;                                                                   \
        }                                                                                \
    } while (0)

static void print_metrics(const char *label, const AeroMetrics *m) {
    printf("%-8s drag %8.3f N (+- %.3f)  Cd %.3f  frontal area %.3f m^2  "
           "KE ratio %.3f  collisions %llu  H_s %.0f\n",
           label, m->drag_force, m->drag_force_stderr, m->drag_coefficient, m->frontal_area,
           m->kinetic_energy_ratio, (unsigned long long)m->collisions, m->heightmap_sum);
}

int main(int argc, char **argv) {
    float heights[NY][NX];
    float check[NY * NX];
    AeroModel *model = NULL;
    AeroTunnel *tunnel = NULL;
    AeroTunnelDef def = aero_tunnel_def_default();
    AeroMetrics box, ramp;
    uint32_t nx = 0, ny = 0;
    float voxel = 0.0f;
    int i, j, result = 1;

    def.surface = AERO_SURFACE_SMOOTH;
    def.restitution = 0.5f;
    def.particles = argc > 1 ? (uint32_t)strtoul(argv[1], NULL, 10) : 20000u;
    def.bursts = argc > 2 ? (uint32_t)strtoul(argv[2], NULL, 10) : 4u;

    /* A box from i = 4 to 27 and j = 2 to 9, 1 m tall; the rest of the grid is floor. */
    for (j = 0; j < NY; j++) {
        for (i = 0; i < NX; i++) {
            heights[j][i] = (i >= 4 && i < 28 && j >= 2 && j < 10) ? 1.0f : 0.0f;
        }
    }
    CHECK(aero_model_from_heights(&heights[0][0], NX, NY, VOXEL, &model));
    CHECK(aero_model_dims(model, &nx, &ny, &voxel));
    printf("model %u x %u columns of %.2f m\n", (unsigned)nx, (unsigned)ny, voxel);

    CHECK(aero_tunnel_new(model, &def, &tunnel));
    CHECK(aero_tunnel_run(tunnel));
    CHECK(aero_metrics(tunnel, &box));
    print_metrics("box", &box);

    /* Slope the first 10 columns of the box up from 0 to 1 m: a 45-degree nose. */
    for (j = 2; j < 10; j++) {
        for (i = 4; i < 14; i++) {
            heights[j][i] = (float)(i - 3) * VOXEL;
        }
    }
    CHECK(aero_tunnel_set_heights(tunnel, &heights[0][0], NX * NY));
    CHECK(aero_tunnel_run(tunnel));
    CHECK(aero_metrics(tunnel, &ramp));
    print_metrics("ramp", &ramp);

    /* The model itself is unchanged: the tunnel edits its own copy. */
    CHECK(aero_model_heights(model, check, NX * NY));
    if (check[2 * NX + 4] != 1.0f) {
        fprintf(stderr, "the model changed with the tunnel's heights\n");
        goto done;
    }

    printf("drag change %+.1f %%\n", 100.0 * (ramp.drag_force / box.drag_force - 1.0));
    if (!(box.drag_force > 0.0 && ramp.drag_force < box.drag_force)) {
        fprintf(stderr, "expected the ramp to lower the drag\n");
        goto done;
    }
    result = 0;
done:
    aero_tunnel_free(tunnel);
    aero_model_free(model);
    return result;
}
