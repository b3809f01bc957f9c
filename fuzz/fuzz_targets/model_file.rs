//! Model files (safetensors + JSON metadata): an error naming the file, or a model whose
//! shapes are consistent enough to predict with.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use mbrl::model::ensemble_mlp::Workspace;
use mbrl::model::model_file::ModelFile;

fuzz_target!(|data: &[u8]| {
    match ModelFile::from_bytes(data, Path::new("fuzz.safetensors")) {
        Ok(f) => {
            // A file that loads must be usable: one forward pass over a row per member.
            let m = &f.model;
            let input = vec![0.5f32; m.members() * m.input_dim()];
            let mut x = vec![0.0; input.len()];
            let mut ws = Workspace::new(m.net.shape(), 1);
            m.normalise(&input, &mut x);
            m.net.forward(&x, &mut ws);
        }
        Err(e) => assert!(e.to_string().contains("fuzz.safetensors"), "{e}"),
    }
});
