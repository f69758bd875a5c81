pub use fem;
pub use mbd;
pub use modes;
pub mod fuzz;
pub mod scenes;
