//! What the enums with a wire code or a name share. Their codes, variant lists and names are
//! derived (`num_enum` for the `u32` codes, `strum` for the lists and names); this is the one
//! error a reader of an unknown code gets, and the one way an enum's `ALL` is made.

/// A `u32` on the wire that does not name a variant of the expected enum (a newer peer, or
/// corruption). Kept as an error rather than a panic because a reader must survive it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{value} is not a valid {type_name}")]
pub struct UnknownDiscriminant {
    /// The enum that was expected.
    pub type_name: &'static str,
    /// The raw value found.
    pub value: u32,
}

/// Every code enum decodes with `num_enum`'s derived `TryFrom<u32>`; its error becomes this one
/// error with the enum's name, so `?` gives readers one error type whichever enum failed.
impl<E: num_enum::TryFromPrimitive<Primitive = u32>> From<num_enum::TryFromPrimitiveError<E>>
    for UnknownDiscriminant
{
    fn from(e: num_enum::TryFromPrimitiveError<E>) -> Self {
        Self {
            type_name: E::NAME,
            value: e.number,
        }
    }
}

/// Every variant of a fieldless enum, by value and in declaration order: strum's derived
/// `VariantArray::VARIANTS` as an array of the derived `EnumCount::COUNT`, so an enum's `ALL`
/// is one line and callers can iterate it by value or size arrays by it.
pub const fn variant_array<E: Copy, const N: usize>(variants: &'static [E]) -> [E; N] {
    assert!(variants.len() == N, "N is the enum's COUNT");
    match variants.first_chunk::<N>() {
        Some(all) => *all,
        None => unreachable!(),
    }
}
