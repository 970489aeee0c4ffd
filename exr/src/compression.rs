//! The compressions the writer offers, all lossless.

use serde::{Deserialize, Serialize};

/// Compression of the spectral OpenEXR (all lossless).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ExrCompression {
    /// No compression: the largest files, the fastest to write.
    None,
    /// Run-length encoding.
    Rle,
    /// zlib per scan line (`ZIPS`), compressed here as `Zip` is (files about 2% larger).
    Zips,
    /// zlib per 16 scan lines (`ZIP`), the common default of OpenEXR tools and the default here:
    /// compressed with this crate's literal-only deflate, it takes about 0.6× the CPU time of PIZ
    /// on noisy 81-band textures for a file about 3% larger (the README's texture table).
    #[default]
    Zip,
    /// Wavelet + Huffman per 32 scan lines (`PIZ`, by the `exr` crate): the smallest files.
    Piz,
}

impl ExrCompression {
    /// Parses `none`, `rle`, `zips`, `zip` or `piz`.
    pub fn parse(text: &str) -> Option<ExrCompression> {
        match text.to_ascii_lowercase().as_str() {
            "none" | "uncompressed" => Some(ExrCompression::None),
            "rle" => Some(ExrCompression::Rle),
            "zips" | "zip1" => Some(ExrCompression::Zips),
            "zip" | "zip16" => Some(ExrCompression::Zip),
            "piz" => Some(ExrCompression::Piz),
            _ => None,
        }
    }

    /// The `exr` crate's name for it.
    pub(crate) fn exr(self) -> exr::compression::Compression {
        use exr::compression::Compression as C;
        match self {
            ExrCompression::None => C::Uncompressed,
            ExrCompression::Rle => C::RLE,
            ExrCompression::Zips => C::ZIP1,
            ExrCompression::Zip => C::ZIP16,
            ExrCompression::Piz => C::PIZ,
        }
    }

    /// Whether this crate's own ZIP compresses the blocks (ZIP and ZIPS, on little-endian
    /// machines, whose native bytes are the file's) rather than the `exr` crate.
    pub(crate) fn own_zip(self) -> bool {
        cfg!(target_endian = "little") && matches!(self, ExrCompression::Zip | ExrCompression::Zips)
    }
}
