//! Generates the protocol types from relit.proto with prost (protoc from Debian's
//! protobuf-compiler, installed by scripts/setup.sh). The output lives in OUT_DIR only: it is
//! produced the same way every build and never edited by hand.
fn main() {
    println!("cargo:rerun-if-changed=relit.proto");
    if let Err(e) = prost_build::compile_protos(&["relit.proto"], &["."]) {
        panic!("cannot compile proto/relit.proto (is protoc installed? run scripts/setup.sh): {e}");
    }
}
