// Shared by the mesh targets (included with `include!`): voxelising options that keep every
// loaded mesh on a grid of at most 16 columns per side. With `nx` alone a mesh much wider than
// long (common among random inputs) gets up to 8192 columns across, and casting those rays
// dominated the target while exercising no other code.

fn small_grid(mesh: &aero::model::mesh::Mesh) -> aero::model::mesh::MeshOptions {
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for v in &mesh.vertices {
        for a in 0..2 {
            lo[a] = lo[a].min(v[a]);
            hi[a] = hi[a].max(v[a]);
        }
    }
    let (length, width) = (hi[0] - lo[0], hi[1] - lo[1]);
    aero::model::mesh::MeshOptions {
        nx: 16,
        // Wider than long: size the columns by the width instead (14 inner columns).
        voxel_size: (width > length).then(|| width / 14.0),
        ..Default::default()
    }
}
