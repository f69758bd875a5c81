//! AFL target: the gmsh reader (`flexmb::fuzz::gmsh`). Input: the file's bytes.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        flexmb::fuzz::gmsh(data);
    });
}
