//! AFL target: the modal reader (`flexmb::fuzz::modal`). Input: the file's bytes.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        flexmb::fuzz::modal(data);
        flexmb::fuzz::modal_rechecksummed(data);
    });
}
