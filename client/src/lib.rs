//! The typed client of the uplift service and the pieces of the `uplift` command line.
