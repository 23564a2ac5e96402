//! The presets and loaded models as the wind tunnel sees them, with the heat map as a picture.

use aero::model::image::save_heatmap_png;
use aero::model::VoxelModel;
use aero::tunnel::{evaluate, Tunnel, TunnelDef};

#[test]
fn presets_evaluate_and_heat_maps_write() {
    let dir = std::env::temp_dir().join(format!("aero-model-tunnel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let def = TunnelDef {
        particles: 4096,
        bursts: 2,
        threads: 2,
        ..TunnelDef::default()
    };
    for name in aero::model::PRESETS {
        let model = VoxelModel::preset(name, 64).unwrap();
        let mut tunnel = Tunnel::new(&model, &def).unwrap();
        let metrics = *tunnel.run().unwrap();
        assert!(metrics.drag_force > 0.0, "{name}: {metrics:?}");
        assert!(metrics.particles_hit > 0);
        // The tunnel's frontal area is the model's voxelised frontal area.
        let area = model.frontal_area() as f64;
        assert!(
            (metrics.frontal_area - area).abs() <= 1e-3 * area,
            "{name}: {} vs {area}",
            metrics.frontal_area
        );
        assert_eq!(metrics.heightmap_sum, model.heightmap_sum());
        let heat = tunnel.heatmap().to_vec();
        assert_eq!(heat.len(), model.nx() * model.ny());
        assert!(heat.iter().any(|&c| c > 0.0));
        let path = dir.join(format!("{name}-heat.png"));
        save_heatmap_png(&path, model.nx(), model.ny(), &heat).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 100);
        // The same model through a PNG round trip measures the same.
        let png = dir.join(format!("{name}.png"));
        aero::model::heightmap::save_png(&model, &png).unwrap();
        let back = VoxelModel::load(&png, 0.0).unwrap();
        assert_eq!(evaluate(&back, &def).unwrap(), metrics);
    }
}
