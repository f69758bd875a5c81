//! AFL target: the model reader (`flexmb::fuzz::model`). Input: the file's bytes.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        flexmb::fuzz::model(data);
    });
}
