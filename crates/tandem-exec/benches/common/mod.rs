//! Shared by the benches of tandem-exec: the primitives, learned once per run (or loaded from a
//! cache in the temporary directory).

use std::sync::OnceLock;
use tandem_exec::system::{LibraryOptions, PrimitiveLibrary};

/// The default primitives (learned on first use, then cached in the temporary directory).
pub fn lib() -> &'static PrimitiveLibrary {
    static LIB: OnceLock<PrimitiveLibrary> = OnceLock::new();
    LIB.get_or_init(|| {
        let opts = LibraryOptions {
            path: Some(std::env::temp_dir().join("tandem-bench-primitives.json")),
            ..LibraryOptions::default()
        };
        PrimitiveLibrary::load_or_learn(&opts)
            .expect("primitives")
            .0
    })
}
