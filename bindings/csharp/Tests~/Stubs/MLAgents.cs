// Stand-ins for the ML-Agents types (com.unity.ml-agents 2.x/3.x) the DesignAgent sample uses,
// so that Mono's compiler checks it and the sample check can run an episode outside Unity.
using System.Collections.Generic;
using UnityEngine;

namespace Unity.MLAgents.Sensors
{
    public class VectorSensor
    {
        public readonly List<float> Observations = new List<float>();
        public void AddObservation(float observation) { Observations.Add(observation); }
        public void AddObservation(IList<float> observation) { Observations.AddRange(observation); }
    }
}

namespace Unity.MLAgents.Actuators
{
    public struct ActionSegment<T> where T : struct
    {
        readonly T[] array;
        public ActionSegment(T[] array) { this.array = array; }
        public int Length { get { return array == null ? 0 : array.Length; } }
        public T this[int index] { get { return array[index]; } set { array[index] = value; } }
    }

    public readonly struct ActionBuffers
    {
        public ActionSegment<float> ContinuousActions { get; }
        public ActionSegment<int> DiscreteActions { get; }
        public ActionBuffers(float[] continuous, int[] discrete)
        {
            ContinuousActions = new ActionSegment<float>(continuous);
            DiscreteActions = new ActionSegment<int>(discrete);
        }
    }

    public struct ActionSpec
    {
        public int NumContinuousActions;
        public static ActionSpec MakeContinuous(int n) { ActionSpec s; s.NumContinuousActions = n; return s; }
    }
}

namespace Unity.MLAgents.Policies
{
    public class BrainParameters
    {
        public int VectorObservationSize = 1;
        public Unity.MLAgents.Actuators.ActionSpec ActionSpec;
    }

    public class BehaviorParameters : MonoBehaviour
    {
        public BrainParameters BrainParameters = new BrainParameters();
    }
}

namespace Unity.MLAgents
{
    using Unity.MLAgents.Actuators;
    using Unity.MLAgents.Sensors;

    public class Agent : MonoBehaviour
    {
        public int MaxStep;
        public float Reward { get; private set; }
        public int CompletedEpisodes { get; private set; }
        public virtual void Initialize() { }
        public virtual void OnEpisodeBegin() { }
        public virtual void CollectObservations(VectorSensor sensor) { }
        public virtual void OnActionReceived(ActionBuffers actions) { }
        public virtual void Heuristic(in ActionBuffers actionsOut) { }
        public void AddReward(float increment) { Reward += increment; }
        public void EndEpisode() { CompletedEpisodes++; }
    }
}
