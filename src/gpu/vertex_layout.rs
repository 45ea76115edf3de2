//! [`VertexLayout`]: where a host's vertex buffer keeps the positions the denoiser moves.

/// Where the positions (and optionally normals) sit in a host's vertex buffer: vertex i's
/// position is three f32 at `offset + i · stride` bytes, its normal at `normal_offset + i ·
/// stride`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VertexLayout {
    /// Byte offset of vertex 0's position (multiple of 4).
    pub offset: u64,
    /// Bytes from one vertex to the next (multiple of 4, at least 12).
    pub stride: u64,
    /// Byte offset of vertex 0's normal, when the denoiser should rewrite the normals (the
    /// area-weighted normals of the new surface) so lighting follows the new shape; `None`
    /// leaves them as they are (stale after a denoise).
    pub normal_offset: Option<u64>,
}

impl VertexLayout {
    /// Tightly packed xyz, no normals.
    pub const PACKED: Self = Self {
        offset: 0,
        stride: 12,
        normal_offset: None,
    };

    /// Interleaved vertices: the position at `offset` bytes of a `stride`-byte vertex.
    pub const fn interleaved(offset: u64, stride: u64) -> Self {
        Self {
            offset,
            stride,
            normal_offset: None,
        }
    }

    /// The same layout with the normals at `normal_offset` rewritten by every denoise.
    pub const fn with_normals(self, normal_offset: u64) -> Self {
        Self {
            normal_offset: Some(normal_offset),
            ..self
        }
    }
}
