/*
 * act: load a trained policy and act with it.
 *
 *   act POLICY [STEPS [OUT.onnx]]
 *
 * POLICY is a policy saved by training (.safetensors, runs natively) or an ONNX model with
 * the Unity ML-Agents interface (.onnx, runs in ONNX Runtime: set ORT_DYLIB_PATH to
 * libonnxruntime.so, or call aero_ort_init). The program feeds STEPS (default 5) synthetic
 * observations, printing each deterministic action as "action T: A0 A1 ...", then resets the
 * policy and checks that the first step repeats exactly. With OUT.onnx it also exports the
 * policy as ONNX.
 */
#include <stdio.h>
#include <stdlib.h>

#include "aero.h"

static int fail(const char *what, AeroStatus status) {
    fprintf(stderr, "act: %s failed: %s (%s)\n", what, aero_status_string(status),
            aero_last_error());
    return EXIT_FAILURE;
}

/* Observation value k of step t: a fixed pattern in [-1, 1], exact in float. */
static void observe(float *obs, uint32_t size, uint32_t step) {
    uint32_t k;
    for (k = 0; k < size; ++k) {
        obs[k] = (float)((k * 7u + step * 3u) % 17u) / 8.0f - 1.0f;
    }
}

static void print_action(uint32_t step, const float *action, uint32_t size) {
    uint32_t k;
    printf("action %u:", (unsigned)step);
    for (k = 0; k < size; ++k) {
        printf(" %.9g", (double)action[k]);
    }
    printf("\n");
}

int main(int argc, char **argv) {
    AeroPolicy *policy = NULL;
    AeroStatus status;
    uint32_t obs_size = 0, act_size = 0, step, steps = 5, k;
    float *obs = NULL, *action = NULL, *first = NULL;
    int result = EXIT_FAILURE;

    if (argc < 2 || argc > 4) {
        fprintf(stderr, "usage: act POLICY [STEPS [OUT.onnx]]\n");
        return 2;
    }
    if (argc >= 3) {
        steps = (uint32_t)strtoul(argv[2], NULL, 10);
    }

    status = aero_policy_load(argv[1], &policy);
    if (status != AERO_OK) {
        return fail("aero_policy_load", status);
    }
    status = aero_policy_sizes(policy, &obs_size, &act_size);
    if (status != AERO_OK) {
        aero_policy_free(policy);
        return fail("aero_policy_sizes", status);
    }
    printf("policy: %u observations, %u actions\n", (unsigned)obs_size, (unsigned)act_size);

    obs = (float *)malloc(obs_size * sizeof *obs);
    action = (float *)malloc(act_size * sizeof *action);
    first = (float *)malloc(act_size * sizeof *first);
    if (obs == NULL || action == NULL || first == NULL) {
        fprintf(stderr, "act: out of memory\n");
        goto done;
    }

    for (step = 0; step < steps; ++step) {
        observe(obs, obs_size, step);
        status = aero_policy_act(policy, obs, obs_size, action, act_size);
        if (status != AERO_OK) {
            fail("aero_policy_act", status);
            goto done;
        }
        print_action(step, action, act_size);
        if (step == 0) {
            for (k = 0; k < act_size; ++k) {
                first[k] = action[k];
            }
        }
    }

    /* A new episode: memory (if any) is cleared, so step 0 repeats exactly. */
    status = aero_policy_reset(policy);
    if (status != AERO_OK) {
        fail("aero_policy_reset", status);
        goto done;
    }
    observe(obs, obs_size, 0);
    status = aero_policy_act(policy, obs, obs_size, action, act_size);
    if (status != AERO_OK) {
        fail("aero_policy_act", status);
        goto done;
    }
    for (k = 0; k < act_size && steps > 0; ++k) {
        if (action[k] != first[k]) {
            fprintf(stderr, "act: after reset, action %u is %g, not %g\n", (unsigned)k,
                    (double)action[k], (double)first[k]);
            goto done;
        }
    }
    printf("reset: step 0 repeats\n");

    /* A wrong length is an error with a message, and nothing is written. */
    status = aero_policy_act(policy, obs, obs_size - 1, action, act_size);
    if (status != AERO_ERROR_INVALID_ARGUMENT) {
        fprintf(stderr, "act: short observation gave status %u\n", (unsigned)status);
        goto done;
    }
    printf("short observation: %s\n", aero_last_error());

    if (argc == 4) {
        status = aero_policy_export_onnx(policy, argv[3]);
        if (status != AERO_OK) {
            fail("aero_policy_export_onnx", status);
            goto done;
        }
        printf("exported: %s\n", argv[3]);
    }
    result = EXIT_SUCCESS;

done:
    free(obs);
    free(action);
    free(first);
    aero_policy_free(policy);
    return result;
}
