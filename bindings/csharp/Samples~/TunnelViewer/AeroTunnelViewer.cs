// Unity sample: runs the wind tunnel frame
// by frame with aero_tunnel_step and draws the live particles as points.
using Aero;
using UnityEngine;

public class AeroTunnelViewer : MonoBehaviour
{
    [Tooltip("Built-in car: f1, duesen-bayern, corvette-c8")]
    public string preset = "f1";
    [Tooltip("Columns along the car")]
    public int nx = 64;
    [Tooltip("Particles per burst")]
    public int particles = 16384;
    [Tooltip("Air speed, mph (10..120)")]
    public float airSpeedMph = 60f;
    [Tooltip("Simulation steps per rendered frame")]
    public int stepsPerFrame = 2;
    public float pointSize = 0.02f;
    public Color particleColour = new Color(0.3f, 0.7f, 1f);

    Model model;
    Tunnel tunnel;
    ParticleSystem.Particle[] points = new ParticleSystem.Particle[0];
    ParticleSystem system;

    void Start()
    {
        model = Model.Preset(preset, nx);
        TunnelDef def = TunnelDef.Default();
        def.particles = (uint)particles;
        def.air_speed_mph = airSpeedMph;
        tunnel = new Tunnel(model, def);
        system = gameObject.AddComponent<ParticleSystem>();
        var main = system.main;
        main.simulationSpace = ParticleSystemSimulationSpace.Local;
        main.maxParticles = particles;
        var emission = system.emission;
        emission.enabled = false;
    }

    void Update()
    {
        tunnel.Step(stepsPerFrame);
        float[] xyz;
        int n = tunnel.Particles(out xyz);
        if (points.Length < n)
        {
            points = new ParticleSystem.Particle[n];
        }
        for (int k = 0; k < n; k++)
        {
            // aero is z-up with x along the flow; Unity is y-up.
            points[k].position = new Vector3(xyz[3 * k], xyz[3 * k + 2], xyz[3 * k + 1]);
            points[k].startSize = pointSize;
            points[k].startColor = particleColour;
            points[k].remainingLifetime = 1f;
        }
        system.SetParticles(points, n);
    }

    void OnGUI()
    {
        Metrics m = tunnel.GetMetrics();
        GUILayout.Label(string.Format("drag {0:F1} N   KE {1:F1} J   collisions {2}",
            m.drag_force, m.kinetic_energy, m.collisions));
    }

    void OnDestroy()
    {
        if (tunnel != null) tunnel.Dispose();
        if (model != null) model.Dispose();
    }
}
