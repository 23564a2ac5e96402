// Unity sample (needs the ML-Agents package, com.unity.ml-agents 2.0 or later; the assembly
// definition sets AERO_MLAGENTS when it is installed): an ML-Agents Agent that reshapes a car in
// aero's design environment. The observation is the library's own (aero_env_reset/step), so it
// is exactly what aero's exported policies expect: 133 values for the default 16 x 8 control
// grid (one per cell and five more). Put it on a GameObject with Behavior Parameters (vector
// observation size = ObservationSize, continuous actions = ActionSize) and either a policy
// exported by `aero export-onnx` / Policy.ExportOnnx as its Model, or train with mlagents-learn.
#if AERO_MLAGENTS
using Aero;
using Unity.MLAgents;
using Unity.MLAgents.Actuators;
using Unity.MLAgents.Policies;
using Unity.MLAgents.Sensors;
using UnityEngine;

public class AeroDesignAgent : Agent
{
    [Tooltip("Built-in car: f1, duesen-bayern, corvette-c8")]
    public string preset = "f1";
    [Tooltip("Columns along the car")]
    public int nx = 64;
    [Tooltip("Particles per burst of each design evaluation")]
    public int particles = 4096;
    [Tooltip("Seed of the first episode; each episode uses the next")]
    public ulong seed = 1;

    Model model;
    DesignEnv env;
    float[] observation;
    float[] action;

    /// <summary>Length of the observation the library builds (133 with the default grid).</summary>
    public int ObservationSize { get { return env == null ? 0 : env.ObservationSize; } }

    /// <summary>Continuous actions per step: one per control cell.</summary>
    public int ActionSize { get { return env == null ? 0 : env.ActionSize; } }

    public override void Initialize()
    {
        model = Model.Preset(preset, nx);
        EnvDef def = EnvDef.Default();
        def.tunnel.particles = (uint)particles;
        env = new DesignEnv(model, def);
        action = new float[env.ActionSize];
        BehaviorParameters behaviour = GetComponent<BehaviorParameters>();
        if (behaviour != null)
        {
            BrainParameters brain = behaviour.BrainParameters;
            if (brain.VectorObservationSize != env.ObservationSize
                || brain.ActionSpec.NumContinuousActions != env.ActionSize)
            {
                Debug.LogError(string.Format(
                    "AeroDesignAgent: Behavior Parameters need {0} vector observations and {1} "
                    + "continuous actions, not {2} and {3}", env.ObservationSize, env.ActionSize,
                    brain.VectorObservationSize, brain.ActionSpec.NumContinuousActions));
            }
        }
        // A design episode ends at the environment's time horizon, not at MaxStep.
        MaxStep = 0;
    }

    public override void OnEpisodeBegin()
    {
        observation = env.Reset(seed++);
    }

    public override void CollectObservations(VectorSensor sensor)
    {
        sensor.AddObservation(observation);
    }

    public override void OnActionReceived(ActionBuffers actions)
    {
        ActionSegment<float> continuous = actions.ContinuousActions;
        for (int k = 0; k < action.Length; k++)
        {
            action[k] = Mathf.Clamp(continuous[k], -1f, 1f);
        }
        EnvStep step = env.Step(action);
        observation = step.Observation;
        AddReward(step.Reward);
        if (step.Done)
        {
            EndEpisode();
        }
    }

    public override void Heuristic(in ActionBuffers actionsOut)
    {
        ActionSegment<float> continuous = actionsOut.ContinuousActions;
        for (int k = 0; k < continuous.Length; k++)
        {
            continuous[k] = 0f;  // keep the design as it is
        }
    }

    /// <summary>The current design's column heights, m, [ny][nx] row-major.</summary>
    public float[] Heights()
    {
        return env.Heights();
    }

    void OnDestroy()
    {
        if (env != null) env.Dispose();
        if (model != null) model.Dispose();
    }
}
#endif
