/*
 * evaluate: put a built-in car in the wind tunnel and print its metrics.
 *
 *   evaluate [preset] [nx] [particles] [bursts] [air_speed_mph]
 *
 * preset is f1 (default), duesen-bayern or corvette-c8; nx the columns along the car.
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

int main(int argc, char **argv) {
    const char *preset = argc > 1 ? argv[1] : "f1";
    uint32_t nx = argc > 2 ? (uint32_t)strtoul(argv[2], NULL, 10) : 128u;
    AeroTunnelDef def = aero_tunnel_def_default();
    AeroModel *model = NULL;
    AeroTunnel *tunnel = NULL;
    AeroMetrics m;
    uint32_t cols = 0, rows = 0;
    float voxel = 0.0f;
    int result = 1;

    if (argc > 3) def.particles = (uint32_t)strtoul(argv[3], NULL, 10);
    if (argc > 4) def.bursts = (uint32_t)strtoul(argv[4], NULL, 10);
    if (argc > 5) def.air_speed_mph = (float)atof(argv[5]);
    if (aero_version() != AERO_VERSION_NUMBER) {
        fprintf(stderr, "header %s does not match library %s\n", "aero.h",
                aero_version_string());
        return 1;
    }

    CHECK(aero_model_preset(preset, nx, &model));
    CHECK(aero_model_dims(model, &cols, &rows, &voxel));
    CHECK(aero_tunnel_new(model, &def, &tunnel));
    CHECK(aero_tunnel_run(tunnel));
    CHECK(aero_metrics(tunnel, &m));

    printf("aero %s: %s, %u x %u columns of %.4f m, %u particles x %u bursts at %.0f mph\n",
           aero_version_string(), preset, (unsigned)cols, (unsigned)rows, voxel,
           (unsigned)def.particles, (unsigned)def.bursts, def.air_speed_mph);
    printf("drag_force           %.4f N (stderr %.4f)\n", m.drag_force, m.drag_force_stderr);
    printf("lift_force           %.4f N\n", m.lift_force);
    printf("side_force           %.4f N\n", m.side_force);
    printf("drag_coefficient     %.4f\n", m.drag_coefficient);
    printf("frontal_area         %.4f m^2\n", m.frontal_area);
    printf("kinetic_energy       %.4f J\n", m.kinetic_energy);
    printf("kinetic_energy_ratio %.4f\n", m.kinetic_energy_ratio);
    printf("collision_count      %.4f\n", m.collision_count);
    printf("collisions           %llu\n", (unsigned long long)m.collisions);
    printf("particles            %llu emitted, %llu hit, %llu exited, %llu absorbed\n",
           (unsigned long long)m.particles_emitted, (unsigned long long)m.particles_hit,
           (unsigned long long)m.particles_exited, (unsigned long long)m.particles_absorbed);
    printf("heightmap_sum        %.0f voxels\n", m.heightmap_sum);
    printf("simulated_time       %.6f s\n", m.simulated_time);
    if (!(m.drag_force > 0.0) || m.particles_emitted == 0 ||
        m.particles_exited + m.particles_absorbed != m.particles_emitted) {
        fprintf(stderr, "implausible metrics: no drag or particles not accounted for\n");
        goto done;
    }
    result = 0;
done:
    aero_tunnel_free(tunnel);
    aero_model_free(model);
    return result;
}
