pub use fem;
pub use mbd;
pub use modes;
