//! Mesh voxelisation: boxes, spheres, round trips, orientation presets, broken files.

use std::path::{Path, PathBuf};

use aero::model::mesh::{
    load_mesh, voxelize, voxelize_triangles, Axis, Mesh, MeshOptions, Orientation, Reduce, Unit,
};
use aero::model::{obj, VoxelModel};
use aero::Error;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aero-voxelize-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A closed axis-aligned box from `lo` to `hi`, outward winding.
fn box_mesh(lo: [f32; 3], hi: [f32; 3]) -> Mesh {
    let mut vertices = Vec::new();
    for k in 0..8 {
        vertices.push([
            if k & 1 == 0 { lo[0] } else { hi[0] },
            if k & 2 == 0 { lo[1] } else { hi[1] },
            if k & 4 == 0 { lo[2] } else { hi[2] },
        ]);
    }
    let quads = [
        [0, 2, 3, 1], // -z
        [4, 5, 7, 6], // +z
        [0, 1, 5, 4], // -y
        [2, 6, 7, 3], // +y
        [0, 4, 6, 2], // -x
        [1, 3, 7, 5], // +x
    ];
    let mut indices = Vec::new();
    for q in quads {
        indices.push([q[0], q[1], q[2]]);
        indices.push([q[0], q[2], q[3]]);
    }
    Mesh::new(vertices, indices)
}

/// A UV sphere of radius `r` centred at `c`.
fn uv_sphere(c: [f32; 3], r: f32, segments: usize, rings: usize) -> Mesh {
    let mut vertices = vec![[c[0], c[1], c[2] - r]];
    for ring in 1..rings {
        let theta = std::f32::consts::PI * ring as f32 / rings as f32;
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            vertices.push([
                c[0] + r * theta.sin() * phi.cos(),
                c[1] + r * theta.sin() * phi.sin(),
                c[2] - r * theta.cos(),
            ]);
        }
    }
    vertices.push([c[0], c[1], c[2] + r]);
    let top = (vertices.len() - 1) as u32;
    let at = |ring: usize, s: usize| (1 + (ring - 1) * segments + s % segments) as u32;
    let mut indices = Vec::new();
    for s in 0..segments {
        indices.push([0, at(1, s + 1), at(1, s)]);
        indices.push([top, at(rings - 1, s), at(rings - 1, s + 1)]);
    }
    for ring in 1..rings - 1 {
        for s in 0..segments {
            indices.push([at(ring, s), at(ring, s + 1), at(ring + 1, s + 1)]);
            indices.push([at(ring, s), at(ring + 1, s + 1), at(ring + 1, s)]);
        }
    }
    Mesh::new(vertices, indices)
}

/// A wedge pointing forward (low nose at x = 0 rising to the tail at x = 3) with a fin on the
/// +y (right) side, in aero axes.
fn wedge_aero() -> Mesh {
    let mut mesh = Mesh::default();
    let v = [
        [0.0, -0.9, 0.0],
        [3.0, -0.9, 0.0],
        [3.0, 0.9, 0.0],
        [0.0, 0.9, 0.0],
        [0.0, -0.9, 0.1],
        [3.0, -0.9, 1.0],
        [3.0, 0.9, 1.0],
        [0.0, 0.9, 0.1],
    ];
    mesh.vertices.extend_from_slice(&v);
    for q in [
        [0, 3, 2, 1],
        [4, 5, 6, 7],
        [0, 1, 5, 4],
        [3, 7, 6, 2],
        [0, 4, 7, 3],
        [1, 2, 6, 5],
    ] {
        mesh.indices.push([q[0], q[1], q[2]]);
        mesh.indices.push([q[0], q[2], q[3]]);
    }
    let fin = box_mesh([2.0, 0.5, 0.0], [2.6, 0.8, 1.6]);
    let base = mesh.vertices.len() as u32;
    mesh.vertices.extend(fin.vertices);
    mesh.indices
        .extend(fin.indices.iter().map(|t| t.map(|k| k + base)));
    mesh
}

fn with_vertices(mesh: &Mesh, f: impl Fn([f32; 3]) -> [f32; 3]) -> Mesh {
    Mesh::new(
        mesh.vertices.iter().map(|&p| f(p)).collect(),
        mesh.indices.clone(),
    )
}

fn write_obj(mesh: &Mesh, path: &Path) {
    let mut text = String::from("# test mesh\n");
    for v in &mesh.vertices {
        text += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    for t in &mesh.indices {
        text += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    std::fs::write(path, text).unwrap();
}

fn write_binary_stl(mesh: &Mesh, path: &Path) {
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(mesh.indices.len() as u32).to_le_bytes());
    for t in &mesh.indices {
        b.extend_from_slice(&[0u8; 12]);
        for &k in t {
            for c in mesh.vertices[k as usize] {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0, 0]);
    }
    std::fs::write(path, b).unwrap();
}

fn write_ascii_stl(mesh: &Mesh, path: &Path) {
    let mut text = String::from("solid test\n");
    for t in &mesh.indices {
        text += "facet normal 0 0 0\nouter loop\n";
        for &k in t {
            let v = mesh.vertices[k as usize];
            text += &format!("vertex {} {} {}\n", v[0], v[1], v[2]);
        }
        text += "endloop\nendfacet\n";
    }
    text += "endsolid test\n";
    std::fs::write(path, text).unwrap();
}

fn options(nx: usize) -> MeshOptions {
    MeshOptions {
        nx,
        ..MeshOptions::default()
    }
}

#[test]
fn box_gives_its_height_in_every_interior_column() {
    let (w, l, h) = (1.8f32, 4.0f32, 1.2f32);
    let mesh = box_mesh([10.0, -3.0, 5.0], [10.0 + l, -3.0 + w, 5.0 + h]);
    for (k, reduce) in [(1, Reduce::Max), (3, Reduce::Max), (3, Reduce::Mean)] {
        let opts = MeshOptions {
            supersample: k,
            reduce,
            ..options(64)
        };
        let (model, report) = voxelize(&mesh, &opts).unwrap();
        let dx = model.voxel_size();
        assert_eq!(model.nx(), 64);
        assert!((dx - l / 62.0).abs() < 1e-6);
        assert_eq!(model.ny(), (w / dx).round() as usize + 2);
        assert_eq!((report.triangles, report.degenerate_triangles), (12, 0));
        assert!((report.length - l).abs() < 1e-5 && (report.width - w).abs() < 1e-5);
        assert!((report.height - h).abs() < 1e-5);
        for j in 0..model.ny() {
            for i in 0..model.nx() {
                let z = model.height(i, j);
                let interior = (1..model.nx() - 1).contains(&i) && (1..model.ny() - 1).contains(&j);
                if interior {
                    assert!((z - h).abs() <= 2.0 * f32::EPSILON * 6.2, "({i},{j}) = {z}");
                } else if k == 1 {
                    assert_eq!(z, 0.0, "margin column ({i},{j})");
                }
            }
        }
        let area = model.frontal_area();
        assert!(
            (area - w * h).abs() <= dx * w,
            "frontal area {area} vs {}",
            w * h
        );
    }
}

#[test]
fn units_and_scale_convert_to_metres() {
    let mesh = box_mesh([0.0, 0.0, 0.0], [400.0, 180.0, 120.0]);
    let opts = MeshOptions {
        unit: Unit::Centimetre,
        ..options(64)
    };
    let (cm, _) = voxelize(&mesh, &opts).unwrap();
    assert!((cm.length() - 64.0 * 4.0 / 62.0).abs() < 1e-4);
    assert!((cm.max_height() - 1.2).abs() < 1e-5);
    let mm = with_vertices(&mesh, |p| p.map(|c| c * 10.0));
    let opts = MeshOptions {
        unit: Unit::Millimetre,
        ..options(64)
    };
    let (mm, _) = voxelize(&mm, &opts).unwrap();
    assert!((mm.max_height() - 1.2).abs() < 1e-5);
    let opts = MeshOptions {
        scale: 0.5,
        unit: Unit::Centimetre,
        ..options(64)
    };
    let (half, _) = voxelize(&mesh, &opts).unwrap();
    assert!((half.max_height() - 0.6).abs() < 1e-5);
    let opts = MeshOptions {
        voxel_size: Some(0.1),
        unit: Unit::Centimetre,
        ..options(64)
    };
    let (fixed, _) = voxelize(&mesh, &opts).unwrap();
    assert_eq!((fixed.nx(), fixed.ny(), fixed.voxel_size()), (42, 20, 0.1));
}

#[test]
fn sphere_matches_the_analytic_top_profile() {
    // The finer sphere has enough triangles to be split into several BVH slabs across y.
    for (segments, rings) in [(96, 48), (320, 160)] {
        check_sphere(segments, rings);
    }
}

fn check_sphere(segments: usize, rings: usize) {
    let r = 1.0f32;
    let mesh = uv_sphere([3.0, 1.0, -2.0], r, segments, rings);
    assert_eq!(mesh.indices.len(), 2 * segments * (rings - 1));
    let (model, _) = voxelize(&mesh, &options(66)).unwrap();
    let dx = model.voxel_size();
    let (cx, cy) = (model.nx() as f32 / 2.0, model.ny() as f32 / 2.0);
    let mut checked = 0;
    for j in 0..model.ny() {
        for i in 0..model.nx() {
            let x = (i as f32 + 0.5 - cx) * dx;
            let y = (j as f32 + 0.5 - cy) * dx;
            let rho = (x * x + y * y).sqrt();
            let h = model.height(i, j);
            if rho <= r - 2.0 * dx {
                let expected = r + (r * r - rho * rho).sqrt();
                assert!((h - expected).abs() <= dx, "({i},{j}): {h} vs {expected}");
                checked += 1;
            } else if rho >= r + dx {
                assert_eq!(h, 0.0, "({i},{j}) outside the sphere");
            }
        }
    }
    assert!(checked > 2000, "{checked}");
}

#[test]
fn exported_presets_voxelise_back_to_the_same_heights() {
    for name in aero::model::PRESETS {
        for nx in [32, 96] {
            let model = VoxelModel::preset(name, nx).unwrap();
            let path = temp(&format!("roundtrip-{name}-{nx}.obj"));
            obj::save_obj(&model, &path).unwrap();
            let mesh = load_mesh(&path).unwrap();
            assert_eq!(mesh.orientation, Some(Orientation::AERO_OBJ));
            let opts = MeshOptions {
                orientation: Orientation::AERO_OBJ,
                ..options(nx)
            };
            let (back, _) = voxelize(&mesh, &opts).unwrap();
            assert_eq!(
                (back.nx(), back.ny()),
                (model.nx(), model.ny()),
                "{name} nx={nx}"
            );
            assert!((back.voxel_size() - model.voxel_size()).abs() <= 1e-6 * model.voxel_size());
            // Identical heights in whole voxels (the column width differs in the last bit).
            let voxels = |m: &VoxelModel| -> Vec<u32> {
                m.heights()
                    .iter()
                    .map(|h| (h / m.voxel_size()).round() as u32)
                    .collect()
            };
            assert_eq!(voxels(&back), voxels(&model), "{name} nx={nx}");
            for (a, b) in back.heights().iter().zip(model.heights()) {
                assert!((a - b).abs() <= 1e-5 * b.max(1.0), "{name}: {a} vs {b}");
            }
        }
    }
}

#[test]
fn exported_obj_loads_back_upright_without_options() {
    let model = VoxelModel::preset("corvette-c8", 256).unwrap();
    let voxels = |m: &VoxelModel| -> Vec<u32> {
        m.heights()
            .iter()
            .map(|h| (h / m.voxel_size()).round() as u32)
            .collect()
    };
    for up in [obj::ObjUp::Y, obj::ObjUp::Z] {
        let path = temp(&format!("upright-{up:?}.obj"));
        obj::save_obj_with(&model, &path, up).unwrap();
        let back = VoxelModel::load(&path, 0.0).unwrap();
        assert_eq!((back.nx(), back.ny()), (256, model.ny()), "{up:?}");
        assert_eq!(voxels(&back), voxels(&model), "{up:?}");
    }
    // Files without the comment are read in aero axes; a bad preset name is a format error.
    let bad = temp("bad-orientation.obj");
    std::fs::write(
        &bad,
        "# aero-orientation: sideways\nv 0 0 0\nv 1 0 0\nv 0 1 1\nf 1 2 3\n",
    )
    .unwrap();
    expect_format(&bad, "aero-orientation");
}

#[test]
fn orientation_presets_bring_every_convention_to_the_same_car() {
    let aero_mesh = wedge_aero();
    let (reference, _) = voxelize(&aero_mesh, &options(40)).unwrap();
    // The reference itself: nose low at small x, tail high, fin on the +y side.
    let j_mid = reference.ny() / 2;
    assert!(reference.height(2, j_mid) < 0.3 && reference.height(30, j_mid) > 0.7);
    let fin_i = (2.3 / 3.0 * 38.0) as usize + 1;
    let fin_plus = (0..reference.ny())
        .filter(|&j| reference.height(fin_i, j) > 1.2)
        .collect::<Vec<_>>();
    assert!(
        !fin_plus.is_empty() && fin_plus.iter().all(|&j| j > j_mid),
        "{fin_plus:?}"
    );

    // (orientation, aero point → file point), written out by hand for each convention.
    type ToFile = fn([f32; 3]) -> [f32; 3];
    let cases: Vec<(Orientation, ToFile)> = vec![
        (Orientation::BLENDER, |[x, y, z]| [-y, x, z]),
        (Orientation::UNITY, |[x, y, z]| [-y, z, -x]),
        (Orientation::AERO_OBJ, |[x, y, z]| [x, z, -y]),
        (
            Orientation::new(Axis::PosX, Axis::PosZ).unwrap(),
            |[x, y, z]| [-x, -y, z],
        ),
        (
            Orientation::new(Axis::NegZ, Axis::PosY).unwrap(),
            |[x, y, z]| [y, z, x],
        ),
    ];
    for (orientation, to_file) in cases {
        let file_mesh = with_vertices(&aero_mesh, to_file);
        let opts = MeshOptions {
            orientation,
            ..options(40)
        };
        let (model, _) = voxelize(&file_mesh, &opts).unwrap();
        assert_eq!(model.heights(), reference.heights(), "{orientation:?}");
        // The wrong convention does not give the same car.
        let (wrong, _) = voxelize(&file_mesh, &options(40)).unwrap();
        assert_ne!(wrong.heights(), reference.heights(), "{orientation:?}");
    }
    assert!(Orientation::new(Axis::PosX, Axis::NegX).is_err());
    assert!(Orientation::preset("maya").is_err());
    assert_eq!(
        Orientation::preset("Blender").unwrap(),
        Orientation::BLENDER
    );
}

#[test]
fn imperfect_meshes_still_voxelise() {
    let mut mesh = box_mesh([0.0, 0.0, 0.0], [4.0, 2.0, 1.0]);
    let (clean, _) = voxelize(&mesh, &options(32)).unwrap();
    // Inconsistent winding, a missing side (open edges), duplicate vertices and degenerate
    // triangles (a repeated index, a zero-area sliver).
    mesh.indices[2].swap(0, 1);
    mesh.indices.truncate(10);
    let dup = mesh.vertices.len() as u32;
    mesh.vertices.push(mesh.vertices[4]);
    mesh.indices.push([dup, 5, 7]);
    mesh.indices.push([0, 0, 1]);
    let a = mesh.vertices.len() as u32;
    mesh.vertices
        .extend_from_slice(&[[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [2.0, 0.0, 0.5]]);
    mesh.indices.push([a, a + 1, a + 2]);
    let (model, report) = voxelize(&mesh, &options(32)).unwrap();
    assert_eq!(report.degenerate_triangles, 2);
    // The copied vertex makes [dup, 5, 7] the top triangle [5, 4, 7] again.
    assert_eq!(report.duplicate_triangles, 1);
    assert_eq!(report.triangles, 13);
    assert_eq!(model.heights(), clean.heights());
}

/// Copies of one triangle, by index or with copied vertices, are dropped before the BVH is
/// built: a mesh of 2,000,000 copies used to take gigabytes and minutes, every ray visiting
/// every copy under one shared box.
#[test]
fn copies_of_one_triangle_are_dropped_before_the_bvh() {
    let clean = box_mesh([0.0, 0.0, 0.0], [4.0, 2.0, 1.0]);
    let (expected, _) = voxelize(&clean, &options(32)).unwrap();
    let mut mesh = clean.clone();
    let top = mesh.indices[2];
    let copies = 25_000;
    for k in 0..copies {
        if k % 2 == 0 {
            mesh.indices.push(top);
        } else {
            // The same triangle through fresh vertices, in another winding.
            let at = mesh.vertices.len() as u32;
            for v in [top[2], top[1], top[0]] {
                mesh.vertices.push(mesh.vertices[v as usize]);
            }
            mesh.indices.push([at, at + 1, at + 2]);
        }
    }
    let (model, report) = voxelize(&mesh, &options(32)).unwrap();
    assert_eq!(report.triangles, 12 + copies);
    assert_eq!(report.duplicate_triangles, copies);
    assert_eq!(report.degenerate_triangles, 0);
    assert_eq!(model.heights(), expected.heights());
}

#[test]
fn files_load_by_format_and_through_voxel_model_load() {
    let mesh = box_mesh([0.0, 0.0, 0.0], [4.0, 2.0, 1.0]);
    let obj_path = temp("box.obj");
    let bin = temp("box.stl");
    let ascii = temp("box-ascii.stl");
    write_obj(&mesh, &obj_path);
    write_binary_stl(&mesh, &bin);
    write_ascii_stl(&mesh, &ascii);
    let (expected, _) = voxelize(&mesh, &options(256)).unwrap();
    for path in [&obj_path, &bin, &ascii] {
        let loaded = load_mesh(path).unwrap();
        assert_eq!(loaded.indices.len(), 12, "{path:?}");
        let (model, _) = voxelize(&loaded, &options(256)).unwrap();
        assert_eq!(model.heights(), expected.heights(), "{path:?}");
        // VoxelModel::load: 0 = nx 256, else the column width.
        let auto = VoxelModel::load(path, 0.0).unwrap();
        assert_eq!(auto.nx(), 256);
        assert_eq!(auto.heights(), expected.heights());
        assert_eq!(auto.name(), path.file_stem().unwrap().to_str().unwrap());
        let sized = VoxelModel::load(path, 0.1).unwrap();
        assert_eq!((sized.nx(), sized.ny(), sized.voxel_size()), (42, 22, 0.1));
    }
    // PNG through the same entry point, including by signature under another extension.
    let png = temp("box-heights.png");
    aero::model::heightmap::save_png(&expected, &png).unwrap();
    assert_eq!(VoxelModel::load(&png, 0.0).unwrap().nx(), 256);
    let odd = temp("box-heights.dat");
    std::fs::copy(&png, &odd).unwrap();
    assert_eq!(VoxelModel::load(&odd, 0.0).unwrap().nx(), 256);
    assert!(matches!(
        VoxelModel::load(&png, -1.0),
        Err(Error::InvalidArgument(_))
    ));
}

fn expect_format(path: &Path, needle: &str) {
    match load_mesh(path) {
        Err(Error::Format { path: p, message }) => {
            assert_eq!(p, path.display().to_string());
            assert!(
                message.contains(needle),
                "{path:?}: {message:?} lacks {needle:?}"
            );
        }
        other => panic!("{path:?}: expected a format error, got {other:?}"),
    }
}

#[test]
fn broken_files_give_clear_errors() {
    match load_mesh(&temp("missing.obj")) {
        Err(Error::Io { path, .. }) => assert!(path.contains("missing.obj")),
        other => panic!("expected an I/O error, got {other:?}"),
    }
    let empty_obj = temp("empty.obj");
    std::fs::write(&empty_obj, "").unwrap();
    expect_format(&empty_obj, "empty");
    let empty_stl = temp("empty.stl");
    std::fs::write(&empty_stl, "").unwrap();
    expect_format(&empty_stl, "empty");

    let no_faces = temp("no-faces.obj");
    std::fs::write(&no_faces, "v 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
    expect_format(&no_faces, "no triangles");

    let nan = temp("nan.obj");
    std::fs::write(&nan, "v 0 0 0\nv nan 0 0\nv 0 1 1\nf 1 2 3\n").unwrap();
    expect_format(&nan, "non-finite");

    // OBJ files cut off in the middle of a vertex or a face.
    let cut_vertex = temp("cut-vertex.obj");
    std::fs::write(&cut_vertex, "v 0 0 0\nv 1 0 0\nv 0 1 1\nf 1 2 3\nv 0.5 0.").unwrap();
    expect_format(&cut_vertex, "OBJ");
    let cut_face = temp("cut-face.obj");
    std::fs::write(&cut_face, "v 0 0 0\nv 1 0 0\nv 0 1 1\nf 1 2").unwrap();
    expect_format(&cut_face, "no triangles");

    let bad_index = temp("bad-index.obj");
    std::fs::write(&bad_index, "v 0 0 0\nv 1 0 0\nv 0 1 1\nf 1 2 9\n").unwrap();
    assert!(matches!(load_mesh(&bad_index), Err(Error::Format { .. })));

    // Binary STL whose header promises more triangles than the file holds.
    let mesh = box_mesh([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
    let whole = temp("whole.stl");
    write_binary_stl(&mesh, &whole);
    let bytes = std::fs::read(&whole).unwrap();
    let cut = temp("truncated.stl");
    std::fs::write(&cut, &bytes[..84 + 50 * 5 + 20]).unwrap();
    expect_format(&cut, "truncated");
    let stub = temp("stub.stl");
    std::fs::write(&stub, &bytes[..40]).unwrap();
    expect_format(&stub, "truncated");

    let garbage = temp("garbage.stl");
    std::fs::write(&garbage, b"solid x\nfacet normal oops\n").unwrap();
    assert!(matches!(load_mesh(&garbage), Err(Error::Format { .. })));

    // Huge coordinates load but are refused by the voxeliser with a hint.
    let huge = temp("huge.obj");
    std::fs::write(&huge, "v 0 0 0\nv 1e30 0 0\nv 0 1 1\nf 1 2 3\n").unwrap();
    let mesh = load_mesh(&huge).unwrap();
    match voxelize(&mesh, &options(64)) {
        Err(Error::InvalidArgument(m)) => assert!(m.message.contains("--unit"), "{m}"),
        other => panic!("expected InvalidArgument, got {other:?}"),
    }
}

#[test]
fn raw_triangle_input_is_checked() {
    let opts = options(64);
    assert!(voxelize_triangles(&[[0.0; 3]; 3], &[], &opts).is_err());
    assert!(voxelize_triangles(&[[0.0; 3]; 3], &[[0, 1, 3]], &opts).is_err());
    let flat = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    assert!(voxelize_triangles(&flat, &[[0, 1, 2]], &opts).is_err());
    let sliver = [[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [2.0, 0.0, 2.0]];
    assert!(voxelize_triangles(&sliver, &[[0, 1, 2]], &opts).is_err());
    let tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 1.0]];
    let (model, _) = voxelize_triangles(&tri, &[[0, 1, 2]], &opts).unwrap();
    assert!(model.max_height() > 0.9);
    for bad in [
        MeshOptions {
            nx: 2,
            ..opts.clone()
        },
        MeshOptions {
            scale: 0.0,
            ..opts.clone()
        },
        MeshOptions {
            supersample: 0,
            ..opts.clone()
        },
        MeshOptions {
            voxel_size: Some(f32::NAN),
            ..opts.clone()
        },
    ] {
        assert!(matches!(
            voxelize_triangles(&tri, &[[0, 1, 2]], &bad),
            Err(Error::InvalidArgument(_))
        ));
    }
}

#[test]
fn result_does_not_depend_on_the_thread_count() {
    let mesh = uv_sphere([0.0, 0.0, 0.0], 1.0, 256, 128);
    let opts = MeshOptions {
        supersample: 2,
        reduce: Reduce::Mean,
        ..options(128)
    };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| voxelize(&mesh, &opts).unwrap().0)
    };
    assert_eq!(run(1).heights(), run(2).heights());
}

#[test]
fn a_cancelled_voxelisation_stops_and_an_uncancelled_one_is_unchanged() {
    use aero::model::mesh::{voxelize_controlled, VoxelizeControl};
    use std::time::{Duration, Instant};

    let mesh = uv_sphere([0.0, 0.0, 0.6], 0.5, 48, 24);
    let (plain, _) = voxelize(&mesh, &options(64)).unwrap();
    let control = VoxelizeControl::new();
    let (watched, _) = voxelize_controlled(&mesh, &options(64), &control).unwrap();
    assert_eq!(plain.heights(), watched.heights());
    let columns = plain.nx() * plain.ny();
    assert_eq!(control.progress(), (columns, columns));

    let stopped = VoxelizeControl::new();
    stopped.cancel();
    match voxelize_controlled(&mesh, &options(64), &stopped) {
        Err(Error::Cancelled(m)) => assert!(m.contains("before it started"), "{m}"),
        other => panic!("expected Cancelled, got {other:?}"),
    }

    // About 2048 x 2048 columns of 8 x 8 rays (a quarter of a billion) take minutes; a flag
    // set from another thread stops them within a column's rays per worker.
    let huge = MeshOptions {
        nx: 2048,
        supersample: 8,
        ..MeshOptions::default()
    };
    let control = VoxelizeControl::new();
    let started = Instant::now();
    let result = std::thread::scope(|scope| {
        scope.spawn(|| {
            std::thread::sleep(Duration::from_millis(200));
            control.cancel();
        });
        voxelize_controlled(&mesh, &huge, &control)
    });
    let (done, total) = control.progress();
    match result {
        Err(Error::Cancelled(m)) => assert!(m.contains("while casting rays"), "{m}"),
        other => panic!("expected Cancelled, got {other:?}"),
    }
    assert!(total > 2048 * 2000 && done < total, "{done} of {total}");
    assert!(
        started.elapsed() < Duration::from_secs(20),
        "{:?}",
        started.elapsed()
    );
}
