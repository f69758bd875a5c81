pub use fem;
