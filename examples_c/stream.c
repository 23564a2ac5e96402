/*
 * stream: step the tunnel frame by frame, as a renderer would, and write every particle
 * position of every frame to a CSV file for plotting.
 *
 *   stream particles.csv [frames] [steps_per_frame] [particles]
 *
 * CSV columns: frame, time_s, x_m, y_m, z_m. The car is a 2 m block with a sloped nose on a
 * 0.1 m grid; the stepped solver releases one burst after the other.
 */
#include <stdio.h>
#include <stdlib.h>

#include "aero.h"

#define NX 24
#define NY 10

#define CHECK(call)                                                                      \
    do {                                                                                 \
        AeroStatus status_ = (call);                                                     \
        if (status_ != AERO_OK) {                                                        \
            fprintf(stderr, "%s: %s\n  %s\n", #call, aero_status_string(status_),        \
                    aero_last_error());                                                  \
            goto done;                                                                   \
        }                                                                                \
    } while (0)

int main(int argc, char **argv) {
    float heights[NY][NX];
    AeroModel *model = NULL;
    AeroTunnel *tunnel = NULL;
    AeroTunnelDef def = aero_tunnel_def_default();
    AeroMetrics metrics;
    FILE *csv = NULL;
    float *xyz = NULL;
    size_t capacity = 0, count = 0, rows = 0, most = 0, k;
    unsigned frames, steps, frame;
    int i, j, result = 1;

    if (argc < 2) {
        fprintf(stderr, "usage: %s out.csv [frames] [steps_per_frame] [particles]\n", argv[0]);
        return 2;
    }
    frames = argc > 2 ? (unsigned)strtoul(argv[2], NULL, 10) : 60u;
    steps = argc > 3 ? (unsigned)strtoul(argv[3], NULL, 10) : 4u;
    def.particles = argc > 4 ? (uint32_t)strtoul(argv[4], NULL, 10) : 2000u;
    def.bursts = 2;

    for (j = 0; j < NY; j++) {
        for (i = 0; i < NX; i++) {
            int inside = i >= 2 && i < 22 && j >= 2 && j < 8;
            heights[j][i] = inside ? (i < 6 ? 0.2f * (float)(i - 1) : 0.8f) : 0.0f;
        }
    }
    CHECK(aero_model_from_heights(&heights[0][0], NX, NY, 0.1f, &model));
    CHECK(aero_tunnel_new(model, &def, &tunnel));

    csv = fopen(argv[1], "w");
    if (csv == NULL) {
        perror(argv[1]);
        goto done;
    }
    fprintf(csv, "frame,time_s,x_m,y_m,z_m\n");
    for (frame = 0; frame < frames; frame++) {
        CHECK(aero_tunnel_step(tunnel, steps));
        CHECK(aero_metrics(tunnel, &metrics));
        /* Two-call pattern: ask for the count, grow the buffer, then fetch. */
        CHECK(aero_tunnel_particles(tunnel, NULL, 0, &count));
        if (3 * count > capacity) {
            float *grown = (float *)realloc(xyz, 3 * count * sizeof(float));
            if (grown == NULL) {
                fprintf(stderr, "out of memory\n");
                goto done;
            }
            xyz = grown;
            capacity = 3 * count;
        }
        if (count > 0) {
            CHECK(aero_tunnel_particles(tunnel, xyz, capacity, &count));
        }
        for (k = 0; k < count; k++) {
            fprintf(csv, "%u,%.6f,%.4f,%.4f,%.4f\n", frame, metrics.simulated_time, xyz[3 * k],
                    xyz[3 * k + 1], xyz[3 * k + 2]);
        }
        rows += count;
        most = count > most ? count : most;
    }
    printf("%u frames of %u steps: %lu positions written to %s, at most %lu particles a frame\n",
           frames, steps, (unsigned long)rows, argv[1], (unsigned long)most);
    printf("after %.4f s: %llu particles emitted, %llu hit the car, drag so far %.3f N\n",
           metrics.simulated_time, (unsigned long long)metrics.particles_emitted,
           (unsigned long long)metrics.particles_hit, metrics.drag_force);
    if (rows == 0 || metrics.particles_hit == 0) {
        fprintf(stderr, "expected particles in flight and hitting the car\n");
        goto done;
    }
    result = 0;
done:
    if (csv != NULL && fclose(csv) != 0) {
        perror(argv[1]);
        result = 1;
    }
    free(xyz);
    aero_tunnel_free(tunnel);
    aero_model_free(model);
    return result;
}
