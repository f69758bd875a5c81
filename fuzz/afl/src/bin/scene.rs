//! AFL target: the scene reader and builder (`flexmb::fuzz::scene`). Input: the scene
//! file's bytes; relative modal files resolve in `$FLEXMB_FUZZ_SCENE_DIR` (run.sh puts
//! the seed scene's `p.modal` there), or the working directory.
use std::path::PathBuf;
use std::sync::LazyLock;

static SCENE_PATH: LazyLock<PathBuf> = LazyLock::new(|| {
    std::env::var_os("FLEXMB_FUZZ_SCENE_DIR")
        .map(PathBuf::from)
        .unwrap_or_default()
        .join("scene.toml")
});

fn main() {
    afl::fuzz!(|data: &[u8]| {
        flexmb::fuzz::scene(data, &SCENE_PATH);
    });
}
