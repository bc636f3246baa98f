//! Reading a mappable buffer back to the host: the one place the host waits on the device.

use super::error::GpuError;

/// `len` values of `T` from the start of `buf` (MAP_READ), after the device has finished
/// all submitted work; `after_wait` is asked before the mapping is taken, so a device found
/// lost while waiting ends the read with its error.
pub(super) fn read<T: bytemuck::Pod>(
    device: &wgpu::Device,
    buf: &wgpu::Buffer,
    len: usize,
    after_wait: impl FnOnce() -> Result<(), GpuError>,
) -> Result<Vec<T>, GpuError> {
    let bytes = (len * size_of::<T>()) as u64;
    let slice = buf.slice(..bytes.max(4));
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .map_err(|e| GpuError::Lost(e.to_string()))?;
    after_wait()?;
    rx.recv()
        .map_err(|e| GpuError::Lost(e.to_string()))?
        .map_err(|e| GpuError::Lost(e.to_string()))?;
    let view = slice
        .get_mapped_range()
        .map_err(|e| GpuError::Lost(format!("{e:?}")))?;
    let out = bytemuck::cast_slice::<u8, T>(&view[..bytes as usize]).to_vec();
    drop(view);
    buf.unmap();
    Ok(out)
}
