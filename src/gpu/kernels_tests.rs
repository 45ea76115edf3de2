//! Tests of the kernel registry (`gpu::kernels`): every shader module validates with naga,
//! declarations match the WGSL, forms per variant, workgroup folding.

use super::*;

fn parse(file: &str, precision: Precision) -> (naga::Module, naga::valid::ModuleInfo, String) {
    let src = source(file, precision);
    let module = naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{file}.wgsl ({precision:?}): {}", e.emit_to_string(&src)));
    let mut caps = match precision {
        Precision::F32 => naga::valid::Capabilities::empty(),
        Precision::F16 => naga::valid::Capabilities::SHADER_FLOAT16,
    };
    if super::module(file).subgroup {
        // Without the capability a subgroup module must not validate: its flag is true.
        let plain = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
            .validate(&module);
        assert!(plain.is_err(), "{file} is marked subgroup but uses none");
        caps |= naga::valid::Capabilities::SUBGROUP;
    }
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
        .validate(&module)
        .unwrap_or_else(|e| panic!("{file} ({precision:?}): {}", e.emit_to_string(&src)));
    (module, info, src)
}

#[test]
fn kernel_variant_names_parse() {
    let all = wgpu::Features::SUBGROUP;
    let none = wgpu::Features::empty();
    for auto in Variant::ALL.iter().copied() {
        for v in [None, Some(""), Some("auto"), Some(" auto ")] {
            assert_eq!(Variant::choose(v, auto, all).unwrap(), auto);
        }
    }
    for &v in Variant::ALL {
        assert_eq!(
            Variant::choose(Some(v.name()), Variant::Cpu, all).unwrap(),
            v
        );
    }
    let e = Variant::choose(Some("fast"), Variant::Cpu, all)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("cpu") && e.contains("tiled") && e.contains("subgroup"),
        "{e}"
    );
    // Subgroups only where the device has them.
    let e = Variant::choose(Some("subgroup"), Variant::Tiled, none)
        .unwrap_err()
        .to_string();
    assert!(e.contains("SUBGROUP"), "{e}");
    assert_eq!(
        Variant::choose(Some("tiled"), Variant::Cpu, none).unwrap(),
        Variant::Tiled
    );
}

/// Every WGSL file parses and validates with naga, with no adapter needed.
#[test]
fn every_shader_validates_with_naga() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".wgsl") && n != "common.wgsl" && n != "render.wgsl")
        .collect();
    on_disk.sort();
    let mut used: Vec<String> = SOURCES
        .iter()
        .flat_map(|s| s.files.iter().map(|f| format!("{f}.wgsl")))
        .collect();
    used.sort();
    used.dedup();
    assert_eq!(
        on_disk, used,
        "every shaders/*.wgsl file is part of a module in SOURCES"
    );
    // Both kernel sets: f32, and f16 storage of the activations and weights.
    for s in SOURCES {
        parse(s.name, Precision::F32);
        parse(s.name, Precision::F16);
    }
    // The picture shader (crate::render) is a render pipeline, not a kernel: on its own.
    let src = crate::render::SHADER;
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("render.wgsl: {}", e.emit_to_string(src)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("render.wgsl: {}", e.emit_to_string(src)));
}

/// Each declaration matches its WGSL: the entry point exists, the uniform at binding 0 has
/// the size of the Rust parameter struct, and every binding the entry point uses is
/// declared with the access the WGSL gives it (and nothing undeclared is used).
#[test]
fn declarations_match_the_wgsl() {
    for (&k, precision) in Kernel::ALL
        .iter()
        .flat_map(|k| [(k, Precision::F32), (k, Precision::F16)])
    {
        let d = k.decl();
        let (module, info, _) = parse(d.file, precision);
        let ep = module
            .entry_points
            .iter()
            .position(|e| e.name == d.entry)
            .unwrap_or_else(|| panic!("{k:?}: no entry {}", d.entry));
        let ep_info = info.get_entry_point(ep);
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        let mut used = Vec::new();
        for (h, var) in module.global_variables.iter() {
            let Some(rb) = &var.binding else { continue };
            if ep_info[h].is_empty() {
                continue;
            }
            assert_eq!(rb.group, 0, "{k:?}");
            used.push(rb.binding);
            if rb.binding == 0 {
                assert_eq!(var.space, naga::AddressSpace::Uniform, "{k:?}: binding 0");
                let size = layouter[var.ty].size as usize;
                assert_eq!(size, d.params, "{k:?}: Params is {size} bytes in WGSL");
                continue;
            }
            let declared = d
                .storage
                .get(rb.binding as usize - 1)
                .unwrap_or_else(|| panic!("{k:?}: binding {} undeclared", rb.binding));
            let naga::AddressSpace::Storage { access } = var.space else {
                panic!("{k:?}: binding {} is not storage", rb.binding)
            };
            let rw = access.contains(naga::StorageAccess::STORE);
            assert_eq!(
                rw,
                *declared == Access::ReadWrite,
                "{k:?}: binding {} access",
                rb.binding
            );
        }
        used.sort();
        let all: Vec<u32> = (0..=d.storage.len() as u32).collect();
        assert_eq!(
            used, all,
            "{k:?}: declared bindings unused by the entry point"
        );
    }
}

#[test]
fn all_lists_the_kernels_in_declaration_order() {
    for (i, &k) in Kernel::ALL.iter().enumerate() {
        assert_eq!(k as usize, i, "{k:?}");
    }
}

#[test]
fn forms_per_variant() {
    for &k in Kernel::ALL {
        let src = module(k.decl().file);
        // The per-group frames fix the layout; the standalone subgroup kernels are per item.
        let frame = src.files.iter().find(|f| f.starts_with("per_group_"));
        match frame {
            Some(&"per_group_thread") => assert!(!k.per_item(), "{k:?}"),
            Some(_) => assert!(k.per_item(), "{k:?}"),
            None if src.subgroup => assert!(k.per_item(), "{k:?}"),
            None => assert!(!k.per_item(), "{k:?}"),
        }
        for &v in Variant::ALL {
            let form = k.form(v);
            assert_eq!(form.form(v), form, "{k:?} on {v:?}: a form is its own form");
            // Only the subgroup variant is sent to subgroup kernels.
            let sg = module(form.decl().file).subgroup;
            assert!(!sg || v.subgroups() || src.subgroup, "{k:?} on {v:?}");
        }
    }
    assert_eq!(Kernel::Filter.form(Variant::Cpu), Kernel::Filter);
    assert_eq!(Kernel::Filter.form(Variant::Tiled), Kernel::FilterWorkgroup);
    assert_eq!(
        Kernel::Filter.form(Variant::Subgroup),
        Kernel::FilterSubgroup
    );
    assert_eq!(Kernel::Pool.form(Variant::Tiled), Kernel::Pool);
    assert_eq!(Kernel::Pool.form(Variant::Subgroup), Kernel::PoolSubgroup);
}

#[test]
fn workgroup_folding() {
    assert_eq!(groups_per_item(0, 65535), (1, 1, 1));
    assert_eq!(groups_per_item(65535, 65535), (65535, 1, 1));
    assert_eq!(groups_per_item(65536, 65535), (65535, 2, 1));
    assert_eq!(groups_1d(1, 65535), (1, 1, 1));
    assert_eq!(groups_1d(64 * 65535, 65535), (65535, 1, 1));
    assert_eq!(groups_1d(64 * 65535 + 1, 65535), (65535, 2, 1));
}
