/* The header compiles as C99 and as C++17, and including it twice is harmless. */
#include "aero.h"
#include "aero.h"

int aero_header_twice_check(void);

int aero_header_twice_check(void) {
    AeroTunnelDef def = aero_tunnel_def_default();
    AeroMetrics metrics;
    AeroModel *model = NULL;
    AeroTunnel *tunnel = NULL;
    (void)metrics;
    (void)model;
    (void)tunnel;
    return (int)def.particles + (int)AERO_OK + (int)AERO_SURFACE_VOXEL + (int)AERO_SOLVER_FREE;
}
