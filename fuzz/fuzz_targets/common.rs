// Shared by the targets (included with `include!`): aero's loaders read paths, so each input
// goes through one scratch file per process in memory-backed /dev/shm when it exists.

fn scratch_file(extension: &str) -> std::path::PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() {
        std::path::PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    dir.join(format!("aero-fuzz-{}.{extension}", std::process::id()))
}

fn with_file<R>(data: &[u8], extension: &str, body: impl FnOnce(&std::path::Path) -> R) -> R {
    let path = scratch_file(extension);
    std::fs::write(&path, data).expect("scratch file");
    body(&path)
}
