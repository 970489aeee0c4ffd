//! The direct field for libraries of many thousands of swatches: the constraint families
//! evaluated at the query ([`field`]) over the candidates of a spatial index ([`index`]).

mod field;
mod index;

pub(super) use field::{DirectField, Swatch};
