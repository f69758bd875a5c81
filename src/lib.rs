pub use fem;
pub use modes;
