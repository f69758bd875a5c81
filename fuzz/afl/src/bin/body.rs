//! AFL target: the body reader (`flexmb::fuzz::body`). Input: the file's bytes.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        flexmb::fuzz::body(data);
    });
}
