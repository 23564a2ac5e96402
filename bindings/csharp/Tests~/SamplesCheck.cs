// Runs the Unity samples' code outside Unity under Mono, against the stand-ins in Stubs/ and
// the real library: the DesignAgent sample plays an episode through the ML-Agents interface.
// Prints one line per check and "N passed, M failed"; exit code 1 on any failure.
using System;
using Aero;
using Unity.MLAgents.Actuators;
using Unity.MLAgents.Policies;
using Unity.MLAgents.Sensors;
using UnityEngine;

public static class SamplesCheck
{
    static int passed, failed;

    static void Check(bool ok, string what)
    {
        Console.WriteLine((ok ? "ok   " : "FAIL ") + what);
        if (ok) passed++; else failed++;
    }

    static AeroDesignAgent NewAgent(int observations, int actions)
    {
        GameObject body = new GameObject();
        BehaviorParameters behaviour = body.AddComponent<BehaviorParameters>();
        behaviour.BrainParameters.VectorObservationSize = observations;
        behaviour.BrainParameters.ActionSpec = ActionSpec.MakeContinuous(actions);
        AeroDesignAgent agent = body.AddComponent<AeroDesignAgent>();
        agent.nx = 32;
        agent.particles = 1024;
        agent.Initialize();
        return agent;
    }

    public static int Main()
    {
        AeroDesignAgent agent = NewAgent(133, 128);
        Check(Debug.Errors.Count == 0, "Behavior Parameters of 133 observations and 128 actions accepted");
        Check(agent.ObservationSize == 133 && agent.ActionSize == 128,
              "observation " + agent.ObservationSize + ", actions " + agent.ActionSize);
        agent.OnEpisodeBegin();
        VectorSensor sensor = new VectorSensor();
        agent.CollectObservations(sensor);
        bool finite = sensor.Observations.Count == 133;
        foreach (float v in sensor.Observations) finite &= !float.IsNaN(v) && !float.IsInfinity(v);
        Check(finite, "CollectObservations adds 133 finite values");

        float[] before = agent.Heights();
        float[] up = new float[agent.ActionSize];
        for (int k = 0; k < up.Length; k++) up[k] = 1f;
        int steps = 0;
        while (agent.CompletedEpisodes == 0 && steps < 1000)
        {
            agent.OnActionReceived(new ActionBuffers(up, new int[0]));
            steps++;
        }
        float[] after = agent.Heights();
        double sumBefore = 0, sumAfter = 0;
        for (int k = 0; k < after.Length; k++) { sumBefore += before[k]; sumAfter += after[k]; }
        Check(agent.CompletedEpisodes == 1 && steps == (int)EnvDef.Default().time_horizon,
              "episode ends at the time horizon (" + steps + " steps)");
        Check(sumAfter > sumBefore && !float.IsNaN(agent.Reward), "actions raised the design; reward " + agent.Reward);

        float[] heuristic = new float[agent.ActionSize];
        for (int k = 0; k < heuristic.Length; k++) heuristic[k] = 5f;
        agent.Heuristic(new ActionBuffers(heuristic, new int[0]));
        Check(Array.TrueForAll(heuristic, a => a == 0f), "heuristic keeps the design");

        NewAgent(6, 2);
        Check(Debug.Errors.Count == 1 && Debug.Errors[0].Contains("133 vector observations"),
              "mismatched Behavior Parameters are reported");

        Console.WriteLine(passed + " passed, " + failed + " failed");
        return failed == 0 ? 0 : 1;
    }
}
