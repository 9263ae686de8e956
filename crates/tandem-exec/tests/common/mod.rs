//! Shared by the integration tests: the primitives learned once per test binary (no cache file,
//! 30 EM iterations: enough for the tests, quicker than the defaults).

use std::sync::OnceLock;
use tandem_exec::system::{LibraryOptions, PrimitiveLibrary};

/// The learned primitives, learned on first use.
pub fn lib() -> &'static PrimitiveLibrary {
    static LIB: OnceLock<PrimitiveLibrary> = OnceLock::new();
    LIB.get_or_init(|| {
        let opts = LibraryOptions {
            cache: false,
            max_iter: 30,
            ..LibraryOptions::default()
        };
        PrimitiveLibrary::learn(&opts).expect("learning the primitives")
    })
}
