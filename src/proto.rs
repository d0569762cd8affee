//! The protobuf wire format, as much as shoal writes: varints and length-delimited fields (the
//! TensorBoard event files and the ONNX models are hand-encoded with it, no protobuf dependency).

/// Appends `v` as a base-128 varint.
pub fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// Appends field `field` with wire type 2 (length-delimited: bytes, strings, messages).
pub fn bytes_field(field: u32, bytes: &[u8], out: &mut Vec<u8>) {
    varint(((field << 3) | 2) as u64, out);
    varint(bytes.len() as u64, out);
    out.extend_from_slice(bytes);
}

/// Appends field `field` with wire type 0 (varint: integers, enums, bools).
pub fn int_field(field: u32, v: i64, out: &mut Vec<u8>) {
    varint((field << 3) as u64, out);
    varint(v as u64, out);
}

/// Appends field `field` with wire type 5 (32-bit: floats).
pub fn f32_field(field: u32, v: f32, out: &mut Vec<u8>) {
    varint(((field << 3) | 5) as u64, out);
    out.extend_from_slice(&v.to_le_bytes());
}

#[cfg(test)]
mod tests {
    //! Known encodings from the protobuf documentation.
    use super::*;

    #[test]
    fn varints_and_fields_encode_as_the_protobuf_docs_show() {
        let mut b = Vec::new();
        varint(300, &mut b);
        assert_eq!(b, [0xac, 0x02]);
        let mut b = Vec::new();
        int_field(1, 150, &mut b);
        assert_eq!(b, [0x08, 0x96, 0x01]);
        let mut b = Vec::new();
        bytes_field(2, b"testing", &mut b);
        assert_eq!(b, [0x12, 0x07, b't', b'e', b's', b't', b'i', b'n', b'g']);
        let mut b = Vec::new();
        int_field(3, -1, &mut b);
        assert_eq!(b.len(), 11, "negative int64 takes ten varint bytes");
    }
}
