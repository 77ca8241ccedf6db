//! include/eco.h is what cbindgen generates from src/lib.rs (with cbindgen.toml).
//! `ECO_C_WRITE_HEADER=1 cargo test -p eco-c --test header` rewrites it after a change.

use std::path::Path;

#[test]
fn the_checked_in_header_is_up_to_date() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml parses");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen reads src/lib.rs")
        .write(&mut generated);
    let generated = String::from_utf8(generated).expect("the header is UTF-8");
    let path = dir.join("include/eco.h");
    if std::env::var_os("ECO_C_WRITE_HEADER").is_some() {
        std::fs::write(&path, &generated).expect("include/eco.h is writable");
    }
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        checked_in == generated,
        "include/eco.h is not what cbindgen generates from src/lib.rs: run ECO_C_WRITE_HEADER=1 cargo test -p eco-c --test header"
    );
}
