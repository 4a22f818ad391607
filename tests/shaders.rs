//! Every WGSL file validated by naga (no GPU needed), and the uniform structs' layout
//! checked against naga's reflection.

use fisheye_stereo::gpu::params::{
    FloorParams, MapParams, RealCameraParams, RemapParams, RenderParams, SgmUniform, ShapeParams, VirtualCameraParams,
};
use fisheye_stereo::gpu::shaders::{validate, Kernel, CAMERA_WGSL, TRIG_WGSL, VIRTUAL_WGSL};
use std::collections::BTreeSet;
use std::mem::{offset_of, size_of};

#[test]
fn every_kernel_and_library_file_validates() {
    for k in Kernel::ALL {
        let (module, _) = validate(k.name(), &k.source()).unwrap_or_else(|e| panic!("{e}"));
        assert!(!module.entry_points.is_empty(), "{}: no entry point", k.name());
    }
    // library files on their own, each with what it depends on
    let chains = [vec![TRIG_WGSL], vec![TRIG_WGSL, CAMERA_WGSL], vec![TRIG_WGSL, CAMERA_WGSL, VIRTUAL_WGSL]];
    for chain in chains {
        validate("library", &chain.join("\n")).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn every_wgsl_file_in_shaders_is_part_of_a_kernel() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/shaders");
    let on_disk: BTreeSet<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".wgsl"))
        .collect();
    let used: BTreeSet<String> = Kernel::ALL.iter().flat_map(|k| k.parts()).map(|(n, _)| n.to_string()).collect();
    assert_eq!(on_disk, used);
    // and the embedded text is the file's text
    for k in Kernel::ALL {
        for (name, text) in k.parts() {
            assert_eq!(std::fs::read_to_string(format!("{dir}/{name}")).unwrap(), text, "{name}");
        }
    }
}

/// (member name, offset) of a WGSL struct, and its size, from naga.
fn wgsl_layout(kernel: Kernel, name: &str) -> (Vec<(String, u32)>, u32) {
    let (module, _) = validate(kernel.name(), &kernel.source()).unwrap();
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                return (members.iter().map(|m| (m.name.clone().unwrap(), m.offset)).collect(), *span);
            }
        }
    }
    panic!("struct {name} not found in {}", kernel.name());
}

fn check(kernel: Kernel, name: &str, rust: &[(&str, usize)], size: usize) {
    let (members, span) = wgsl_layout(kernel, name);
    assert_eq!(span as usize, size, "{name}: WGSL size {span}, Rust size {size}");
    for (m, off) in rust {
        let found = members.iter().find(|(n, _)| n == m).unwrap_or_else(|| panic!("{name}.{m} not in WGSL"));
        assert_eq!(found.1 as usize, *off, "{name}.{m}: WGSL offset {} vs Rust {off}", found.1);
    }
}

#[test]
fn uniform_layouts_match_naga_reflection() {
    check(
        Kernel::RectifyMap,
        "RealCamera",
        &[
            ("width", offset_of!(RealCameraParams, width)),
            ("height", offset_of!(RealCameraParams, height)),
            ("c", offset_of!(RealCameraParams, c)),
            ("h", offset_of!(RealCameraParams, h)),
            ("k", offset_of!(RealCameraParams, k)),
            ("p2", offset_of!(RealCameraParams, p2)),
            ("k4", offset_of!(RealCameraParams, k4)),
            ("cos_max_angle", offset_of!(RealCameraParams, cos_max_angle)),
            ("shape", offset_of!(RealCameraParams, shape)),
        ],
        size_of::<RealCameraParams>(),
    );
    check(
        Kernel::RectifyMap,
        "VirtualCamera",
        &[
            ("width", offset_of!(VirtualCameraParams, width)),
            ("height", offset_of!(VirtualCameraParams, height)),
            ("c", offset_of!(VirtualCameraParams, c)),
            ("h", offset_of!(VirtualCameraParams, h)),
            ("rot0", offset_of!(VirtualCameraParams, rot)),
            ("rot1", offset_of!(VirtualCameraParams, rot) + 16),
            ("rot2", offset_of!(VirtualCameraParams, rot) + 32),
        ],
        size_of::<VirtualCameraParams>(),
    );
    check(
        Kernel::RectifyMap,
        "MapParams",
        &[("virt", offset_of!(MapParams, virt)), ("real", offset_of!(MapParams, real))],
        size_of::<MapParams>(),
    );
    check(
        Kernel::Remap,
        "RemapParams",
        &[
            ("virt", offset_of!(RemapParams, virt)),
            ("real", offset_of!(RemapParams, real)),
            ("stride", offset_of!(RemapParams, stride)),
        ],
        size_of::<RemapParams>(),
    );
    check(
        Kernel::BenchFloor,
        "FloorParams",
        &[
            ("width", offset_of!(FloorParams, width)),
            ("height", offset_of!(FloorParams, height)),
            ("src_width", offset_of!(FloorParams, src_width)),
            ("src_height", offset_of!(FloorParams, src_height)),
        ],
        size_of::<FloorParams>(),
    );
    check(
        Kernel::Sgm,
        "SgmUniform",
        &[
            ("width", offset_of!(SgmUniform, width)),
            ("height", offset_of!(SgmUniform, height)),
            ("nd", offset_of!(SgmUniform, nd)),
            ("ndp", offset_of!(SgmUniform, ndp)),
            ("split", offset_of!(SgmUniform, split)),
            ("p1", offset_of!(SgmUniform, p1)),
            ("p2", offset_of!(SgmUniform, p2)),
            ("lr_tolerance", offset_of!(SgmUniform, lr_tolerance)),
            ("uniqueness", offset_of!(SgmUniform, uniqueness)),
            ("texture_threshold", offset_of!(SgmUniform, texture_threshold)),
        ],
        size_of::<SgmUniform>(),
    );
    check(
        Kernel::RenderScene,
        "RenderParams",
        &[
            ("cam", offset_of!(RenderParams, cam)),
            ("rot0", offset_of!(RenderParams, rot)),
            ("rot1", offset_of!(RenderParams, rot) + 16),
            ("rot2", offset_of!(RenderParams, rot) + 32),
            ("centre", offset_of!(RenderParams, centre)),
            ("n_shapes", offset_of!(RenderParams, n_shapes)),
        ],
        size_of::<RenderParams>(),
    );
    check(
        Kernel::RenderScene,
        "Shape",
        &[
            ("kind", offset_of!(ShapeParams, kind)),
            ("a", offset_of!(ShapeParams, a)),
            ("b", offset_of!(ShapeParams, b)),
            ("colour", offset_of!(ShapeParams, colour)),
        ],
        size_of::<ShapeParams>(),
    );
}
