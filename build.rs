//! `sqlx::migrate!` embeds `migrations/` at compile time; this makes cargo rebuild when a
//! migration changes (stable rustc has no tracked paths for proc macros).

fn main() {
    println!("cargo:rerun-if-changed=migrations");
}
