//! The dashboard in `web/` is embedded at compile time (`include_dir!`), which cargo does not
//! track: rebuild the server whenever a file there changes, so it never serves a stale copy.
fn main() {
    println!("cargo:rerun-if-changed=../web");
}
