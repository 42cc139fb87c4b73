//! The WGSL kernel without an adapter: naga parses and validates both
//! precisions; the Rust twins of the shared structs have the WGSL layouts;
//! neither kernel calls a transcendental builtin (lavapipe returns NaN for
//! them on f64; the f32 kernel runs its CPU twin's functions); the pipeline
//! constants set from Rust are the kernel's overrides.

use naga::valid::{Capabilities, ValidationFlags, Validator};
use rled::gpu::layout::{rust_offsets_f32, rust_offsets_f64};
use rled::gpu::shader::kernel_source;
use rled::sweep::Precision;

fn module(precision: Precision) -> (naga::Module, naga::valid::ModuleInfo) {
    let src = kernel_source(precision);
    let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
    let caps = match precision {
        Precision::F32 => Capabilities::empty(),
        Precision::F64 => Capabilities::FLOAT64,
    };
    let info = Validator::new(ValidationFlags::all(), caps)
        .validate(&module)
        .unwrap_or_else(|e| panic!("{precision:?} kernel does not validate: {}", e.emit_to_string(&src)));
    (module, info)
}

#[test]
fn both_kernels_validate() {
    module(Precision::F32);
    module(Precision::F64);
}

#[test]
fn the_f64_kernel_needs_the_f64_capability() {
    let src = kernel_source(Precision::F64);
    let m = naga::front::wgsl::parse_str(&src).unwrap();
    assert!(Validator::new(ValidationFlags::all(), Capabilities::empty()).validate(&m).is_err());
}

fn check_layout(precision: Precision, expected: Vec<(&'static str, Vec<(&'static str, usize)>, usize)>) {
    let (m, _) = module(precision);
    let mut checked = 0;
    for (_, ty) in m.types.iter() {
        let (Some(name), naga::TypeInner::Struct { members, span }) = (&ty.name, &ty.inner) else { continue };
        let Some((_, fields, size)) = expected.iter().find(|(n, _, _)| n == name) else { continue };
        assert_eq!(*span as usize, *size, "{precision:?} {name}: WGSL size {span}, Rust size {size}");
        assert_eq!(members.len(), fields.len(), "{precision:?} {name}: member count");
        for (m, (field, offset)) in members.iter().zip(fields) {
            assert_eq!(m.name.as_deref(), Some(*field), "{precision:?} {name}: member order");
            assert_eq!(m.offset as usize, *offset, "{precision:?} {name}.{field}: WGSL offset {}, Rust offset {offset}", m.offset);
        }
        checked += 1;
    }
    assert_eq!(checked, 3, "Config, ArmInput and ArmState must all be found");
}

#[test]
fn rust_twins_have_the_wgsl_layouts() {
    check_layout(Precision::F32, rust_offsets_f32());
    check_layout(Precision::F64, rust_offsets_f64());
}

/// The transcendental builtins a module calls, as "Fun in function".
fn transcendental_builtins(m: &naga::Module) -> Vec<String> {
    use naga::MathFunction as F;
    let forbidden =
        [F::Sin, F::Cos, F::Tan, F::Sinh, F::Cosh, F::Tanh, F::Asin, F::Acos, F::Atan, F::Atan2, F::Exp, F::Exp2, F::Log, F::Log2, F::Pow];
    let mut found = Vec::new();
    for (_, f) in m.functions.iter() {
        for (_, e) in f.expressions.iter() {
            if let naga::Expression::Math { fun, .. } = e {
                if forbidden.contains(fun) {
                    found.push(format!("{:?} in {}", fun, f.name.as_deref().unwrap_or("?")));
                }
            }
        }
    }
    found
}

#[test]
fn the_kernels_use_no_transcendental_builtin() {
    // f64: Vulkan defines none for f64 (lavapipe returns NaN). f32: the
    // kernel runs the CPU f32 path's own functions, not the adapter's.
    let (m, _) = module(Precision::F64);
    let found = transcendental_builtins(&m);
    assert!(found.is_empty(), "the f64 kernel calls builtins that are NaN on f64 under Vulkan: {found:?}");
    let (m32, _) = module(Precision::F32);
    let found = transcendental_builtins(&m32);
    assert!(found.is_empty(), "the f32 kernel calls builtins its CPU twin does not have: {found:?}");
    // And the check sees a builtin where there is one.
    let probe = naga::front::wgsl::parse_str("fn f(x: f32) -> f32 { return tanh(x) + sin(x); }").unwrap();
    assert_eq!(transcendental_builtins(&probe), ["Tanh in f", "Sin in f"]);
}

#[test]
fn the_pipeline_constants_are_the_kernels_overrides() {
    // Every value gpu::Specialization sets names an `override` of the kernel,
    // and every override is set: none has a default to fall back on silently.
    let s = rled::scenario::Scenario::parse(&std::fs::read_to_string("scenarios/mc_robust_box50.toml").unwrap(), "test").unwrap();
    let mut set: Vec<&str> = rled::gpu::Specialization::for_batch(&s, &[]).constants().iter().map(|(n, _)| *n).collect();
    set.sort();
    for precision in [Precision::F32, Precision::F64] {
        let (m, _) = module(precision);
        let mut declared: Vec<&str> = m.overrides.iter().map(|(_, o)| o.name.as_deref().unwrap_or("?")).collect();
        declared.sort();
        assert_eq!(declared, set, "{precision:?}");
        let defaulted: Vec<_> = m.overrides.iter().filter(|(_, o)| o.init.is_some()).map(|(_, o)| o.name.clone()).collect();
        assert!(defaulted.is_empty(), "{precision:?} overrides with defaults: {defaulted:?}");
    }
}
