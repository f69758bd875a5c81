//! AFL target: the mtx reader (`flexmb::fuzz::mtx`). Input: the file's bytes.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        flexmb::fuzz::mtx(data);
    });
}
