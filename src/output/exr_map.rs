//! Float32 EXR field maps, written block by block so that memory stays bounded by one block
//! of scan lines whatever the map's size.
//!
//! Channels are named (`B.x`, `Bmag`, `J.xy`, ...); the grid's pose, extents, orientation of
//! the lines and the units of every channel go into text attributes of the header.

use std::io::{Seek, Write};

use exr::block::writer::ChunksWriter;
use exr::block::UncompressedBlock;
use exr::prelude::*;
use smallvec::SmallVec;

/// Supplies the samples of one scan line: `width * channels` values, pixel-major
/// (`row[x * channels + c]`), channels in the order given to [`write_exr`]. Lines are asked for
/// layer by layer, top to bottom.
pub trait RowSource {
    /// Line `y` (0 = the top line of the image) of layer `layer`.
    fn row(&mut self, layer: usize, y: usize) -> std::io::Result<&[f32]>;
}

/// One layer (EXR part) of a map: its name and text attributes.
#[derive(Debug, Clone)]
pub struct ExrLayer {
    /// Layer name, e.g. "field" or "z0003".
    pub name: String,
    /// Text attributes of its header.
    pub attributes: Vec<(String, String)>,
}

/// Writes an EXR of one or more layers of `width x height` float32 pixels with the named
/// channels (a plane map has one layer; a box map one per slice).
pub fn write_exr<W: Write + Seek>(
    out: W,
    width: usize,
    height: usize,
    channels: &[String],
    layers: &[ExrLayer],
    source: &mut dyn RowSource,
) -> std::io::Result<()> {
    // EXR stores channels sorted by name.
    let mut order: Vec<usize> = (0..channels.len()).collect();
    order.sort_by(|a, b| channels[*a].cmp(&channels[*b]));
    let descs: SmallVec<[ChannelDescription; 5]> = order
        .iter()
        .map(|&i| ChannelDescription::new(channels[i].as_str(), SampleType::F32, true))
        .collect();
    let headers: SmallVec<[exr::meta::header::Header; 3]> = layers
        .iter()
        .map(|layer| {
            let mut header = exr::meta::header::Header::new(
                Text::from(layer.name.as_str()),
                (width, height),
                descs.clone(),
            )
            .with_encoding(
                Compression::ZIP16,
                exr::meta::BlockDescription::ScanLines,
                LineOrder::Increasing,
            );
            for (k, v) in &layer.attributes {
                header.own_attributes.other.insert(
                    Text::from(k.as_str()),
                    AttributeValue::Text(Text::from(v.as_str())),
                );
            }
            header
        })
        .collect();
    let nch = channels.len();
    let mut failure: Option<std::io::Error> = None;
    let to_io = |e: exr::error::Error| std::io::Error::other(e.to_string());
    exr::block::write(out, headers, true, |meta, writer| {
        let blocks = meta.collect_ordered_blocks(|index| {
            let chans = &meta.headers[index.layer].channels;
            UncompressedBlock::from_lines(chans, index, |line| {
                let y = line.location.position.y();
                let c = order[line.location.channel];
                match source.row(index.layer, y) {
                    Ok(row) => line
                        .write_samples(|x| row[x * nch + c])
                        .expect("line length matches the image width"),
                    Err(e) => {
                        if failure.is_none() {
                            failure = Some(e);
                        }
                        line.write_samples(|_| 0.0f32).expect("line length");
                    }
                }
            })
        });
        writer
            .on_progress(|_| {})
            .compress_all_blocks_sequential(&meta, blocks)
    })
    .map_err(to_io)?;
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
