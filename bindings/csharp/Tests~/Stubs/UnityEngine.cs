// Stand-ins for the parts of UnityEngine the package's samples use, so that Mono's compiler
// checks the samples (tests/bindings/csharp.rs). Only signatures matter, plus enough behaviour
// (components on a GameObject) for the sample check to drive a component outside Unity.
using System;
using System.Collections.Generic;

namespace UnityEngine
{
    public class Object { }

    public class Component : Object
    {
        internal GameObject owner;
        public GameObject gameObject { get { return owner; } }
        public Transform transform { get { return owner.transform; } }
        public T GetComponent<T>() where T : Component { return owner.GetComponent<T>(); }
    }

    public class Behaviour : Component { public bool enabled = true; }

    public class MonoBehaviour : Behaviour { }

    public sealed class Transform : Component
    {
        public Transform parent;
        public Vector3 localScale;
        public Vector3 localPosition;
    }

    public enum PrimitiveType { Sphere, Capsule, Cylinder, Cube, Plane, Quad }

    public sealed class GameObject : Object
    {
        readonly List<Component> components = new List<Component>();
        public readonly Transform transform;

        public GameObject() { transform = AddComponent<Transform>(); }

        public static GameObject CreatePrimitive(PrimitiveType type) { return new GameObject(); }

        public T AddComponent<T>() where T : Component, new()
        {
            T c = new T();
            c.owner = this;
            components.Add(c);
            return c;
        }

        public T GetComponent<T>() where T : Component
        {
            foreach (Component c in components) if (c is T) return (T)c;
            return null;
        }
    }

    public struct Vector3
    {
        public float x, y, z;
        public Vector3(float x, float y, float z) { this.x = x; this.y = y; this.z = z; }
    }

    public struct Color
    {
        public float r, g, b, a;
        public Color(float r, float g, float b) { this.r = r; this.g = g; this.b = b; a = 1f; }
    }

    public static class Mathf
    {
        public static float Max(float a, float b) { return Math.Max(a, b); }
        public static float Clamp(float v, float lo, float hi) { return Math.Min(Math.Max(v, lo), hi); }
    }

    public static class Time { public static float deltaTime = 0.02f; }

    public static class Debug
    {
        public static readonly List<string> Errors = new List<string>();
        public static void Log(object message) { Console.WriteLine(message); }
        public static void LogError(object message) { Errors.Add(message.ToString()); Console.Error.WriteLine(message); }
    }

    public static class GUILayout { public static void Label(string text) { } }

    [AttributeUsage(AttributeTargets.Field)]
    public sealed class TooltipAttribute : Attribute { public TooltipAttribute(string tooltip) { } }

    public enum ParticleSystemSimulationSpace { Local, World, Custom }

    public sealed class ParticleSystem : Component
    {
        public struct Particle
        {
            public Vector3 position;
            public float startSize;
            public Color startColor;
            public float remainingLifetime;
        }

        public struct MainModule
        {
            public ParticleSystemSimulationSpace simulationSpace { get; set; }
            public int maxParticles { get; set; }
        }

        public struct EmissionModule { public bool enabled { get; set; } }

        public MainModule main { get { return new MainModule(); } }
        public EmissionModule emission { get { return new EmissionModule(); } }
        public void SetParticles(Particle[] particles, int size) { }
    }
}
