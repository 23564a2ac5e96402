/*
 * Bad input through the C API gives a status and a message, never a crash, and leaves
 * out-parameters untouched. Exits 0 when every check passes; prints each failed check.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "aero.h"

static int failures = 0;
static int checks = 0;

/* `status` must be `expected`; a failure status must come with a non-empty message. */
static void expect(AeroStatus status, AeroStatus expected, const char *what, int line) {
    const char *message = aero_last_error();
    checks++;
    if (status != expected) {
        printf("FAIL line %d: %s returned %u (%s), expected %u; message: %s\n", line, what,
               (unsigned)status, aero_status_string(status), (unsigned)expected, message);
        failures++;
    } else if (expected != AERO_OK && message[0] == '\0') {
        printf("FAIL line %d: %s failed without a message\n", line, what);
        failures++;
    } else if (expected == AERO_OK && message[0] != '\0') {
        printf("FAIL line %d: %s succeeded but left a message: %s\n", line, what, message);
        failures++;
    }
}

static void expect_true(int condition, const char *what, int line) {
    checks++;
    if (!condition) {
        printf("FAIL line %d: %s\n", line, what);
        failures++;
    }
}

#define EXPECT(call, expected) expect((call), (expected), #call, __LINE__)
#define EXPECT_TRUE(condition) expect_true((condition), #condition, __LINE__)

enum { NX = 8, NY = 4, N = NX * NY };

/* A sentinel that a failing call must leave in its out-parameter. */
static char sentinel_storage;
#define SENTINEL_MODEL ((AeroModel *)(void *)&sentinel_storage)
#define SENTINEL_TUNNEL ((AeroTunnel *)(void *)&sentinel_storage)

static void check_statuses(void) {
    AeroStatus s;
    for (s = AERO_OK; s <= AERO_ERROR_PANIC; s++) {
        EXPECT_TRUE(strncmp(aero_status_string(s), "AERO_", 5) == 0);
    }
    EXPECT_TRUE(strcmp(aero_status_string(12345u), "unknown AeroStatus") == 0);
    EXPECT_TRUE(strcmp(aero_status_string(0xFFFFFFFFu), "unknown AeroStatus") == 0);
}

static void check_models(const float *heights) {
    AeroModel *model = SENTINEL_MODEL;
    float bad[N];
    float out[N];
    uint32_t nx = 99, ny = 99;
    float voxel = 99.0f;
    AeroModel *good = NULL;
    int k;

    EXPECT(aero_model_from_heights(NULL, NX, NY, 0.1f, &model), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_from_heights(heights, NX, NY, 0.1f, NULL), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_from_heights(heights, 0, NY, 0.1f, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_from_heights(heights, NX, 0, 0.1f, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_from_heights(heights, 100000u, 1, 0.1f, &model),
           AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_from_heights(heights, NX, NY, 0.0f, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_from_heights(heights, NX, NY, -0.1f, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_from_heights(heights, NX, NY, (float)NAN, &model),
           AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_from_heights(heights, NX, NY, (float)INFINITY, &model),
           AERO_ERROR_INVALID_ARGUMENT);
    memcpy(bad, heights, sizeof bad);
    bad[5] = (float)NAN;
    EXPECT(aero_model_from_heights(bad, NX, NY, 0.1f, &model), AERO_ERROR_INVALID_ARGUMENT);
    bad[5] = -1.0f;
    EXPECT(aero_model_from_heights(bad, NX, NY, 0.1f, &model), AERO_ERROR_INVALID_ARGUMENT);
    bad[5] = (float)INFINITY;
    EXPECT(aero_model_from_heights(bad, NX, NY, 0.1f, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT_TRUE(model == SENTINEL_MODEL);

    EXPECT(aero_model_from_heights(heights, NX, NY, 0.1f, &good), AERO_OK);
    EXPECT_TRUE(good != NULL);
    EXPECT(aero_model_dims(NULL, &nx, &ny, &voxel), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_dims(good, NULL, &ny, &voxel), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_dims(good, &nx, NULL, &voxel), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_dims(good, &nx, &ny, NULL), AERO_ERROR_NULL_POINTER);
    EXPECT_TRUE(nx == 99 && ny == 99 && voxel == 99.0f);
    EXPECT(aero_model_dims(good, &nx, &ny, &voxel), AERO_OK);
    EXPECT_TRUE(nx == NX && ny == NY && voxel == 0.1f);

    for (k = 0; k < N; k++) out[k] = -7.0f;
    EXPECT(aero_model_heights(good, out, N - 1), AERO_ERROR_BUFFER_TOO_SMALL);
    EXPECT(aero_model_heights(good, out, 0), AERO_ERROR_BUFFER_TOO_SMALL);
    EXPECT(aero_model_heights(good, NULL, N), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_heights(NULL, out, N), AERO_ERROR_NULL_POINTER);
    EXPECT_TRUE(out[0] == -7.0f && out[N - 1] == -7.0f);
    EXPECT(aero_model_heights(good, out, N), AERO_OK);
    EXPECT_TRUE(memcmp(out, heights, sizeof out) == 0);

    aero_model_free(NULL);
    aero_model_free(good);
}

static void check_named_models(void) {
    AeroModel *model = SENTINEL_MODEL;
    /* A unit cube: 8 corners, 12 triangles. */
    static const float cube[8 * 3] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0,
                                      0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
    static const uint32_t faces[12 * 3] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                           1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
    uint32_t bad_faces[12 * 3];
    float bad_cube[8 * 3];
    FILE *junk;

    EXPECT(aero_model_preset(NULL, 64, &model), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_preset("f1", 64, NULL), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_preset("tesla", 64, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT_TRUE(strstr(aero_last_error(), "corvette-c8") != NULL);
    EXPECT(aero_model_preset("", 64, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_preset("f1\xff\xfe", 64, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT_TRUE(strstr(aero_last_error(), "UTF-8") != NULL);
    EXPECT(aero_model_preset("f1", 0, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_preset("f1", 5, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_preset("f1", 0xFFFFFFFFu, &model), AERO_ERROR_INVALID_ARGUMENT);

    EXPECT(aero_model_generate(17, NULL, 64, NULL), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_generate(17, "boat", 64, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT_TRUE(strstr(aero_last_error(), "sports-car") != NULL);
    EXPECT(aero_model_generate(17, "van\xff", 64, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_generate(17, "van", 8, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_generate(17, NULL, 0xFFFFFFFFu, &model), AERO_ERROR_INVALID_ARGUMENT);
    {
        AeroModel *van = NULL;
        uint32_t nx = 0, ny = 0;
        float dx = 0.0f;
        EXPECT(aero_model_generate(17, "van", 32, &van), AERO_OK);
        EXPECT(aero_model_dims(van, &nx, &ny, &dx), AERO_OK);
        EXPECT_TRUE(nx == 32 && ny > 2 && dx > 0.0f);
        aero_model_free(van);
    }

    EXPECT(aero_model_load(NULL, 0.1f, &model), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_load("car.png", 0.1f, NULL), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_load("", 0.1f, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_load("no-such-dir/car.png", 0.1f, &model), AERO_ERROR_IO);
    EXPECT_TRUE(strstr(aero_last_error(), "no-such-dir/car.png") != NULL);
    EXPECT(aero_model_load("no-such-dir/car.obj", 0.1f, &model), AERO_ERROR_IO);
    EXPECT(aero_model_load("car\xff.png", 0.1f, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_load("car.png", (float)NAN, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_load("car.png", -1.0f, &model), AERO_ERROR_INVALID_ARGUMENT);
    junk = fopen("junk.png", "wb");
    EXPECT_TRUE(junk != NULL);
    if (junk != NULL) {
        fputs("this is not a PNG file", junk);
        fclose(junk);
        EXPECT(aero_model_load("junk.png", 0.1f, &model), AERO_ERROR_FORMAT);
        remove("junk.png");
    }

    EXPECT(aero_model_from_mesh(NULL, 8, faces, 12, 32, &model), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_from_mesh(cube, 8, NULL, 12, 32, &model), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_from_mesh(cube, 8, faces, 12, 32, NULL), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_model_from_mesh(cube, 8, faces, 0, 32, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_from_mesh(cube, 8, faces, 12, 0, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_model_from_mesh(cube, 8, faces, 12, 100000u, &model),
           AERO_ERROR_INVALID_ARGUMENT);
    /* Fewer vertices than the indices use. */
    EXPECT(aero_model_from_mesh(cube, 6, faces, 12, 32, &model), AERO_ERROR_INVALID_ARGUMENT);
    memcpy(bad_faces, faces, sizeof bad_faces);
    bad_faces[7] = 8;
    EXPECT(aero_model_from_mesh(cube, 8, bad_faces, 12, 32, &model), AERO_ERROR_INVALID_ARGUMENT);
    memcpy(bad_cube, cube, sizeof bad_cube);
    bad_cube[4] = (float)NAN;
    EXPECT(aero_model_from_mesh(bad_cube, 8, faces, 12, 32, &model), AERO_ERROR_INVALID_ARGUMENT);
    /* Flat in height: every z = 0. */
    memcpy(bad_cube, cube, sizeof bad_cube);
    bad_cube[14] = bad_cube[17] = bad_cube[20] = bad_cube[23] = 0.0f;
    EXPECT(aero_model_from_mesh(bad_cube, 8, faces, 12, 32, &model), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT_TRUE(model == SENTINEL_MODEL);
}

static void check_defs(const AeroModel *model) {
    AeroTunnel *tunnel = SENTINEL_TUNNEL;
    AeroTunnelDef def;

    memset(&def, 0, sizeof def);
    EXPECT(aero_tunnel_new(model, &def, &tunnel), AERO_ERROR_UNINITIALIZED);
    memset(&def, 0xA5, sizeof def);
    EXPECT(aero_tunnel_new(model, &def, &tunnel), AERO_ERROR_UNINITIALIZED);
    def = aero_tunnel_def_default();
    EXPECT(aero_tunnel_new(NULL, &def, &tunnel), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_new(model, NULL, &tunnel), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_new(model, &def, NULL), AERO_ERROR_NULL_POINTER);

#define BAD_FIELD(field, value)                                                              \
    do {                                                                                     \
        def = aero_tunnel_def_default();                                                     \
        def.field = (value);                                                                 \
        EXPECT(aero_tunnel_new(model, &def, &tunnel), AERO_ERROR_INVALID_ARGUMENT);          \
        EXPECT_TRUE(strstr(aero_last_error(), #field) != NULL);                              \
    } while (0)
    BAD_FIELD(air_speed_mph, 0.0f);
    BAD_FIELD(air_speed_mph, 500.0f);
    BAD_FIELD(air_speed_mph, 9.99f);
    BAD_FIELD(air_speed_mph, (float)NAN);
    BAD_FIELD(air_density, 0.0f);
    BAD_FIELD(air_density, (float)NAN);
    BAD_FIELD(particles, 0u);
    BAD_FIELD(bursts, 0u);
    BAD_FIELD(base_cycle_count, -1.0f);
    BAD_FIELD(particle_radius, -0.01f);
    BAD_FIELD(particle_radius, (float)NAN);
    BAD_FIELD(restitution, 1.5f);
    BAD_FIELD(restitution, (float)NAN);
    BAD_FIELD(friction, -0.5f);
    BAD_FIELD(surface, 7u);
    BAD_FIELD(solver, 0xFFFFFFFFu);
    BAD_FIELD(jitter, (float)NAN);
    BAD_FIELD(yaw_deg, 90.0f);
    BAD_FIELD(yaw_deg, (float)INFINITY);
    BAD_FIELD(time_step, -1.0f);
    BAD_FIELD(margin_upstream, (float)NAN);
    BAD_FIELD(margin_downstream, -1.0f);
    BAD_FIELD(margin_side, (float)-INFINITY);
    BAD_FIELD(margin_top, -0.5f);
    BAD_FIELD(threads, 0xFFFFFFFFu);
#undef BAD_FIELD
    EXPECT_TRUE(tunnel == SENTINEL_TUNNEL);
}

static void check_tunnels(const AeroModel *model, const float *heights) {
    AeroTunnelDef def = aero_tunnel_def_default();
    AeroTunnel *tunnel = NULL;
    AeroMetrics metrics;
    float bad[N + 1];
    float heat[N];
    float xyz[3];
    size_t count = 12345;
    int k;

    def.particles = 64;
    def.bursts = 1;
    EXPECT(aero_tunnel_new(model, &def, &tunnel), AERO_OK);
    EXPECT_TRUE(tunnel != NULL);

    EXPECT(aero_tunnel_set_heights(NULL, heights, N), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_set_heights(tunnel, NULL, N), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_set_heights(tunnel, heights, N - 1), AERO_ERROR_INVALID_ARGUMENT);
    memcpy(bad, heights, N * sizeof(float));
    bad[N] = 0.0f;
    EXPECT(aero_tunnel_set_heights(tunnel, bad, N + 1), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_tunnel_set_heights(tunnel, bad, 0), AERO_ERROR_INVALID_ARGUMENT);
    bad[3] = (float)NAN;
    EXPECT(aero_tunnel_set_heights(tunnel, bad, N), AERO_ERROR_INVALID_ARGUMENT);
    bad[3] = -2.0f;
    EXPECT(aero_tunnel_set_heights(tunnel, bad, N), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_tunnel_set_heights(tunnel, heights, N), AERO_OK);
    EXPECT(aero_tunnel_reserve_height(NULL, 1.0), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_reserve_height(tunnel, (double)NAN), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_tunnel_reserve_height(tunnel, (double)INFINITY), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_tunnel_reserve_height(tunnel, -1.0), AERO_ERROR_INVALID_ARGUMENT);
    EXPECT(aero_tunnel_reserve_height(tunnel, 2.0), AERO_OK);

    EXPECT(aero_tunnel_run(NULL), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_step(NULL, 1), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_reset(NULL), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_reset(tunnel), AERO_OK);

    metrics.drag_force = -123.0;
    EXPECT(aero_metrics(NULL, &metrics), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_metrics(tunnel, NULL), AERO_ERROR_NULL_POINTER);
    EXPECT_TRUE(metrics.drag_force == -123.0);

    EXPECT(aero_tunnel_particles(NULL, NULL, 0, &count), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_particles(tunnel, xyz, 3, NULL), AERO_ERROR_NULL_POINTER);
    EXPECT_TRUE(count == 12345);
    EXPECT(aero_tunnel_particles(tunnel, NULL, 0, &count), AERO_OK);
    EXPECT_TRUE(count == 0);

    /* With particles in flight, a buffer one float short is refused and nothing is written. */
    EXPECT(aero_tunnel_step(tunnel, 3), AERO_OK);
    EXPECT(aero_tunnel_particles(tunnel, NULL, 0, &count), AERO_OK);
    EXPECT_TRUE(count > 0);
    {
        size_t live = count, again = 777;
        float *buffer = (float *)malloc(3 * live * sizeof(float));
        EXPECT_TRUE(buffer != NULL);
        if (buffer != NULL) {
            buffer[0] = -5.0f;
            EXPECT(aero_tunnel_particles(tunnel, buffer, 3 * live - 1, &again),
                   AERO_ERROR_BUFFER_TOO_SMALL);
            EXPECT_TRUE(again == 777 && buffer[0] == -5.0f);
            EXPECT(aero_tunnel_particles(tunnel, buffer, 3 * live, &again), AERO_OK);
            EXPECT_TRUE(again == live && buffer[0] != -5.0f);
            free(buffer);
        }
    }
    EXPECT(aero_tunnel_reset(tunnel), AERO_OK);

    for (k = 0; k < N; k++) heat[k] = -1.0f;
    EXPECT(aero_tunnel_heatmap(NULL, heat, N), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_heatmap(tunnel, NULL, N), AERO_ERROR_NULL_POINTER);
    EXPECT(aero_tunnel_heatmap(tunnel, heat, N - 1), AERO_ERROR_BUFFER_TOO_SMALL);
    EXPECT_TRUE(heat[0] == -1.0f);
    EXPECT(aero_tunnel_heatmap(tunnel, heat, N), AERO_OK);
    EXPECT_TRUE(heat[0] == 0.0f);

    aero_tunnel_free(NULL);
    aero_tunnel_free(tunnel);
}

int main(void) {
    float heights[N];
    AeroModel *model = NULL;
    int k;

    for (k = 0; k < N; k++) heights[k] = (k % NX > 1 && k % NX < 6) ? 0.1f * (float)(k % 3 + 1) : 0.0f;

    check_statuses();
    check_models(heights);
    check_named_models();
    EXPECT(aero_model_from_heights(heights, NX, NY, 0.1f, &model), AERO_OK);
    check_defs(model);
    check_tunnels(model, heights);
    aero_model_free(model);

    printf("%d checks, %d failures\n", checks, failures);
    return failures == 0 ? 0 : 1;
}
