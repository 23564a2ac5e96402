// Unity sample: drives a car design with a trained policy. Each step observes the design, asks the policy for an action (aero_policy_act)
// and applies it through the design environment; the heights are drawn as a grid of cubes.
using Aero;
using UnityEngine;

public class AeroPolicyDesigner : MonoBehaviour
{
    [Tooltip("Policy file (.safetensors or .onnx) from `aero train` or Policy.ExportOnnx")]
    public string policyPath = "policy.onnx";
    [Tooltip("ONNX Runtime library for .onnx policies (onnxruntime.dll / libonnxruntime.so); "
             + "empty: the ORT_DYLIB_PATH environment variable")]
    public string onnxRuntimePath = "";
    public string preset = "f1";
    public int nx = 32;
    [Tooltip("Seconds between design steps")]
    public float interval = 0.5f;

    Model model;
    DesignEnv env;
    Policy policy;
    float[] obs;
    float[] action;
    Transform[] columns;
    float timer;

    void Start()
    {
        model = Model.Preset(preset, nx);
        env = new DesignEnv(model, EnvDef.Default());
        if (policyPath.EndsWith(".onnx", System.StringComparison.OrdinalIgnoreCase))
        {
            // .onnx policies run in ONNX Runtime, which the library loads at run time.
            Policy.InitOnnxRuntime(onnxRuntimePath.Length > 0 ? onnxRuntimePath : null);
        }
        policy = Policy.Load(policyPath);
        obs = env.Reset(1);
        action = new float[policy.ActionSize];
        columns = new Transform[model.Nx * model.Ny];
        for (int k = 0; k < columns.Length; k++)
        {
            GameObject cube = GameObject.CreatePrimitive(PrimitiveType.Cube);
            cube.transform.parent = transform;
            columns[k] = cube.transform;
        }
        Draw();
    }

    void Update()
    {
        timer += Time.deltaTime;
        if (timer < interval) return;
        timer = 0;
        policy.Act(obs, action);
        EnvStep step = env.Step(action);
        obs = step.Observation;
        if (step.Done)
        {
            obs = env.Reset(1);
            policy.Reset();
        }
        Draw();
    }

    void Draw()
    {
        float[] h = env.Heights();
        float dx = model.VoxelSize;
        for (int j = 0; j < model.Ny; j++)
        {
            for (int i = 0; i < model.Nx; i++)
            {
                float height = Mathf.Max(h[j * model.Nx + i], 1e-4f);
                Transform c = columns[j * model.Nx + i];
                c.localScale = new Vector3(dx, height, dx);
                c.localPosition = new Vector3((i + 0.5f) * dx, height / 2, (j + 0.5f) * dx);
            }
        }
    }

    void OnDestroy()
    {
        if (policy != null) policy.Dispose();
        if (env != null) env.Dispose();
        if (model != null) model.Dispose();
    }
}
