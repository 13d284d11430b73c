//! Image files decoded strictly: a file that is cut short or damaged is
//! refused, never padded.
//!
//! The `image` crate's JPEG decoder runs lenient: data that ends early is
//! filled with flat grey and no error is reported, so a truncated JPEG
//! would pass for an image whose lower part is blank. A JPEG is therefore
//! first walked marker by marker, through every scan's entropy-coded data,
//! to its end-of-image marker (`FFD9`); only then decoded. PNG needs no
//! walk: its decoder refuses a file cut short and checks every chunk's CRC.

use image::{DynamicImage, ImageFormat};

/// Decodes a PNG or JPEG file's bytes, refusing one that is truncated or
/// damaged; the error says what is wrong (and where, for a JPEG).
pub fn decode_strict(bytes: &[u8]) -> Result<DynamicImage, String> {
    let format = image::guess_format(bytes).map_err(|e| e.to_string())?;
    if format == ImageFormat::Jpeg {
        check_jpeg(bytes)?;
    }
    image::load_from_memory_with_format(bytes, format).map_err(|e| e.to_string())
}

/// The JPEG markers that stand alone (no length field): TEM and RST0-7.
fn standalone(code: u8) -> bool {
    code == 0x01 || (0xD0..=0xD7).contains(&code)
}

/// Checks that a JPEG file is whole: start-of-image, segments whose
/// lengths fit, at least one scan, every scan's data ended by a marker,
/// and the end-of-image marker (bytes after it are not read).
pub fn check_jpeg(b: &[u8]) -> Result<(), String> {
    let cut = |at: usize, inside: &str| {
        format!(
            "truncated: the file ends at byte {} inside {inside}, before the end-of-image marker (FFD9)",
            at.min(b.len())
        )
    };
    if !b.starts_with(&[0xFF, 0xD8]) {
        return Err("not a JPEG file (no start-of-image marker FFD8)".into());
    }
    let (mut i, mut scans) = (2, 0);
    loop {
        if i >= b.len() {
            return Err(cut(i, "the headers"));
        }
        if b[i] != 0xFF {
            return Err(format!(
                "damaged: byte {:#04x} at offset {i} where a marker should be",
                b[i]
            ));
        }
        // Fill bytes (FF FF ...) may precede a marker's code.
        while b.get(i + 1) == Some(&0xFF) {
            i += 1;
        }
        let Some(&code) = b.get(i + 1) else {
            return Err(cut(i + 1, "a marker"));
        };
        i += 2;
        match code {
            0xD9 if scans > 0 => return Ok(()),
            0xD9 => return Err("damaged: it ends before any image data (no scan)".into()),
            c if standalone(c) => continue,
            _ => {}
        }
        let Some(len) = b
            .get(i..i + 2)
            .map(|l| usize::from(u16::from_be_bytes([l[0], l[1]])))
        else {
            return Err(cut(i, &format!("the length of marker FF{code:02X}")));
        };
        if len < 2 || i + len > b.len() {
            return Err(cut(i + len, &format!("segment FF{code:02X}")));
        }
        i += len;
        if code == 0xDA {
            scans += 1;
            i = scan_end(b, i)
                .ok_or_else(|| cut(b.len(), &format!("scan {scans}'s image data")))?;
        }
    }
}

/// Where the entropy-coded data from `i` ends: the offset of the next
/// marker that is not a stuffed `FF00` or a restart marker; `None` when the
/// file ends first.
fn scan_end(b: &[u8], mut i: usize) -> Option<usize> {
    while i < b.len() {
        if b[i] != 0xFF {
            i += 1;
            continue;
        }
        match *b.get(i + 1)? {
            0x00 | 0xD0..=0xD7 => i += 2,
            // A fill byte: the marker's code comes after it.
            0xFF => i += 1,
            _ => return Some(i),
        }
    }
    None
}
