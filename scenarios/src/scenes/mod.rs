//! Constructors of the built-in scenes.
