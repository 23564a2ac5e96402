/*
 * act_recurrent: act with a recurrent (LSTM) policy for several agents, each carrying its
 * own memory.
 *
 *   act_recurrent POLICY [AGENTS [STEPS]]
 *
 * POLICY is a recurrent policy (.safetensors from training with memory_size > 0, or a
 * recurrent .onnx). The caller owns the memory: one row of aero_policy_memory_size floats per
 * agent, zeros at the start of its episode, passed as memory_in and written back in place as
 * memory_out each step. Agent 0's episode restarts every 8 steps (its row is zeroed). The
 * program prints "action T A: ..." lines, then checks that a restarted agent repeats its
 * first action exactly.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "aero.h"

static int fail(const char *what, AeroStatus status) {
    fprintf(stderr, "act_recurrent: %s failed: %s (%s)\n", what, aero_status_string(status),
            aero_last_error());
    return EXIT_FAILURE;
}

/* Observation value k of agent a at step t: a fixed pattern in [-1, 1]. */
static void observe(float *obs, uint32_t size, uint32_t agent, uint32_t step) {
    uint32_t k;
    for (k = 0; k < size; ++k) {
        obs[k] = (float)((k * 7u + (step % 8u) * 3u + agent * 5u) % 17u) / 8.0f - 1.0f;
    }
}

int main(int argc, char **argv) {
    AeroPolicy *policy = NULL;
    AeroStatus status;
    uint32_t obs_size = 0, act_size = 0, mem_size = 0, agents = 3, steps = 20, t, a, k;
    float *obs = NULL, *memory = NULL, *action = NULL, *first = NULL;
    int result = EXIT_FAILURE;

    if (argc < 2 || argc > 4) {
        fprintf(stderr, "usage: act_recurrent POLICY [AGENTS [STEPS]]\n");
        return 2;
    }
    if (argc >= 3) {
        agents = (uint32_t)strtoul(argv[2], NULL, 10);
    }
    if (argc >= 4) {
        steps = (uint32_t)strtoul(argv[3], NULL, 10);
    }
    if (agents == 0) {
        fprintf(stderr, "act_recurrent: AGENTS must be positive\n");
        return 2;
    }

    status = aero_policy_load(argv[1], &policy);
    if (status != AERO_OK) {
        return fail("aero_policy_load", status);
    }
    status = aero_policy_sizes(policy, &obs_size, &act_size);
    if (status == AERO_OK) {
        status = aero_policy_memory_size(policy, &mem_size);
    }
    if (status != AERO_OK) {
        aero_policy_free(policy);
        return fail("aero_policy_sizes", status);
    }
    printf("policy: %u observations, %u actions, %u floats of memory per agent\n",
           (unsigned)obs_size, (unsigned)act_size, (unsigned)mem_size);
    if (mem_size == 0) {
        fprintf(stderr, "act_recurrent: the policy has no memory (use the act example)\n");
        aero_policy_free(policy);
        return EXIT_FAILURE;
    }

    obs = (float *)malloc((size_t)agents * obs_size * sizeof *obs);
    memory = (float *)calloc((size_t)agents * mem_size, sizeof *memory);
    action = (float *)malloc((size_t)agents * act_size * sizeof *action);
    first = (float *)malloc(act_size * sizeof *first);
    if (obs == NULL || memory == NULL || action == NULL || first == NULL) {
        fprintf(stderr, "act_recurrent: out of memory\n");
        goto done;
    }

    for (t = 0; t < steps; ++t) {
        if (t > 0 && t % 8 == 0) {
            /* Agent 0 starts a new episode: its memory row goes back to zeros. */
            memset(memory, 0, mem_size * sizeof *memory);
        }
        for (a = 0; a < agents; ++a) {
            observe(obs + (size_t)a * obs_size, obs_size, a, t);
        }
        status = aero_policy_act_recurrent(policy, obs, (size_t)agents * obs_size, memory,
                                           memory, (size_t)agents * mem_size, action,
                                           (size_t)agents * act_size);
        if (status != AERO_OK) {
            fail("aero_policy_act_recurrent", status);
            goto done;
        }
        for (a = 0; a < agents; ++a) {
            printf("action %u %u:", (unsigned)t, (unsigned)a);
            for (k = 0; k < act_size; ++k) {
                printf(" %.9g", (double)action[(size_t)a * act_size + k]);
            }
            printf("\n");
        }
        if (t == 0) {
            memcpy(first, action, act_size * sizeof *first);
        } else if (t % 8 == 0 && memcmp(first, action, act_size * sizeof *first) != 0) {
            fprintf(stderr, "act_recurrent: agent 0 did not restart at step %u\n", (unsigned)t);
            goto done;
        }
    }

    /* Acting without memory is refused rather than silently forgetting. */
    status = aero_policy_act(policy, obs, obs_size, action, act_size);
    printf("aero_policy_act without memory: %s\n", aero_status_string(status));
    result = EXIT_SUCCESS;

done:
    free(obs);
    free(memory);
    free(action);
    free(first);
    aero_policy_free(policy);
    return result;
}
