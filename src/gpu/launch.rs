//! One way to launch a kernel of ours through burn's compute client, and one way to read a tensor
//! back to the host.

use burn::backend::Wgpu;
use burn::backend::wgpu::{CubeDim, CubeTensor, SourceKernel};
use burn::cubecl::{CubeCount, server::KernelArguments};
use burn::tensor::{DType, Shape, Tensor};

use crate::gpu::kernels::{EnvKernel, Kernel};

/// The wgpu primitive under a tensor (panics on another backend: a bug, not an input).
pub(crate) fn primitive(t: Tensor<1>) -> CubeTensor {
    t.try_into_primitive::<Wgpu>()
        .unwrap_or_else(|_| panic!("tensor is not on a wgpu device"))
}

/// A primitive as a burn tensor.
pub(crate) fn tensor(x: CubeTensor) -> Tensor<1> {
    Tensor::<1>::from_primitive::<Wgpu>(x)
}

/// An uninitialised `f32` buffer of `len` values (at least one) on `like`'s device.
pub(crate) fn empty(like: &CubeTensor, len: usize) -> CubeTensor {
    let c = &like.client;
    let len = len.max(1);
    CubeTensor::new_contiguous(
        c.clone(),
        like.device.clone(),
        Shape::new([len]),
        c.empty(len * 4),
        DType::F32,
    )
}

/// A small device buffer holding raw bytes (parameters, step info), as a `u32`-sized tensor.
pub(crate) fn bytes(like: &CubeTensor, bytes: &[u8]) -> CubeTensor {
    let c = &like.client;
    CubeTensor::new_contiguous(
        c.clone(),
        like.device.clone(),
        Shape::new([bytes.len() / 4]),
        c.create_from_slice(bytes),
        DType::F32,
    )
}

/// Launches `kernel` with workgroups of `wg` over `threads` invocations (one per row), binding
/// `buffers` in order (`@binding(0)`, `@binding(1)`, …).
pub(crate) fn launch(kernel: Kernel, wg: u32, threads: usize, buffers: &[&CubeTensor]) {
    let c = buffers[0].client.clone();
    c.launch(
        Box::new(SourceKernel::new(
            EnvKernel { kernel, wg },
            CubeDim::new_1d(wg),
        )),
        CubeCount::Static((threads as u32).div_ceil(wg).max(1), 1, 1),
        KernelArguments::new()
            .with_buffers(buffers.iter().map(|b| b.handle.clone().binding()).collect()),
    );
}

/// Host values (row-major) as a `rows × cols` tensor on `device`: the way back of [`host`].
pub fn to_device(
    data: Vec<f32>,
    rows: usize,
    cols: usize,
    device: &burn::tensor::Device,
) -> Tensor<2> {
    Tensor::<2>::from_data(burn::tensor::TensorData::new(data, [rows, cols]), device)
}

/// A tensor of any rank read back to the host as `f32` values, row-major (blocks until the
/// device has computed it).
pub fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 tensor")
}
