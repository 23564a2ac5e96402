/*
 * lattice: measure a built-in car in the lattice-Boltzmann tunnel (continuum air) and print
 * its drag and whether the drag converged.
 *
 *   lattice [preset] [nx] [max_steps]
 *
 * preset is f1 (default), duesen-bayern or corvette-c8; nx the columns along the car (64 is
 * the design loop's resolution); max_steps caps the lattice steps (default 20000).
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
    uint32_t nx = argc > 2 ? (uint32_t)strtoul(argv[2], NULL, 10) : 64u;
    AeroTunnelDef def = aero_tunnel_def_default();
    AeroModel *model = NULL;
    AeroTunnel *tunnel = NULL;
    AeroMetrics m;
    int result = 1;

    def.solver = AERO_SOLVER_LATTICE;
    if (argc > 3) def.lattice_max_steps = (uint32_t)strtoul(argv[3], NULL, 10);
    if (aero_version() != AERO_VERSION_NUMBER) {
        fprintf(stderr, "header does not match library %s\n", aero_version_string());
        return 1;
    }

    CHECK(aero_model_preset(preset, nx, &model));
    CHECK(aero_tunnel_new(model, &def, &tunnel));
    CHECK(aero_tunnel_run(tunnel));
    CHECK(aero_metrics(tunnel, &m));

    printf("aero %s: %s, %u columns, lattice tunnel at %.0f mph\n", aero_version_string(),
           preset, (unsigned)nx, def.air_speed_mph);
    printf("reynolds_number      %.3e (lattice speed %.3f cells/step)\n", m.reynolds_number,
           def.lattice_speed);
    printf("drag_force           %.4f N (stderr %.4f)\n", m.drag_force, m.drag_force_stderr);
    printf("drag_coefficient     %.4f\n", m.drag_coefficient);
    printf("lift_force           %.4f N\n", m.lift_force);
    printf("kinetic_energy_ratio %.4f\n", m.kinetic_energy_ratio);
    printf("lattice_steps        %llu\n", (unsigned long long)m.lattice_steps);
    printf("converged            %s\n", m.converged ? "yes" : "no");
    result = 0;

done:
    aero_tunnel_free(tunnel);
    aero_model_free(model);
    return result;
}
