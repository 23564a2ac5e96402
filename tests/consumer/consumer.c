/* A program outside the source tree that uses an installed aero: checks that the header and
 * the library it loaded agree on the version, then measures a small car in the tunnel.
 * Prints "aero <version>: drag <N> N". */
#include <stdio.h>

#include <aero.h>

int main(void) {
    AeroModel *car = NULL;
    AeroTunnel *tunnel = NULL;
    AeroTunnelDef def = aero_tunnel_def_default();
    AeroMetrics metrics;
    int failed;

    if (aero_version() != AERO_VERSION_NUMBER) {
        fprintf(stderr, "header is %d.%d.%d, library is %s\n", AERO_VERSION_MAJOR,
                AERO_VERSION_MINOR, AERO_VERSION_PATCH, aero_version_string());
        return 1;
    }
    def.particles = 2000;
    def.threads = 1;
    failed = aero_model_preset("f1", 32, &car) != AERO_OK ||
             aero_tunnel_new(car, &def, &tunnel) != AERO_OK ||
             aero_tunnel_run(tunnel) != AERO_OK || aero_metrics(tunnel, &metrics) != AERO_OK;
    if (failed)
        fprintf(stderr, "aero: %s\n", aero_last_error());
    else
        printf("aero %s: drag %.3f N\n", aero_version_string(), metrics.drag_force);
    aero_tunnel_free(tunnel);
    aero_model_free(car);
    return failed;
}
