//! Networks: multilayer perceptrons with exact (erf) GELU, optional spectral
//! normalization, PyTorch-style initialization from our own seeded RNG, and
//! Adam with state that can be saved.

use candle_core::{
    CpuStorage, CustomOp1, CustomOp2, DType, Device, Layout, Result, Shape, Tensor, Var,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::mem::MaybeUninit;

/// Exact GELU, x Phi(x), with a vectorizable erf (Abramowitz and Stegun
/// 7.1.26, |error| < 1.5e-7, below f32 resolution of the result). candle's
/// own `gelu_erf` evaluates a scalar erf per element, which made the 81-action
/// grid pass several times slower than its matrix products.
struct FastGelu;
/// d/dx of GELU: Phi(x) + x phi(x).
struct FastGeluGrad;

const FRAC_1_SQRT_2: f32 = std::f32::consts::FRAC_1_SQRT_2;

/// e^x for x <= 0 without branches, so loops over it vectorize:
/// 2^n by the exponent bits, e^r on [-ln2/2, ln2/2] by its degree-6 Taylor
/// polynomial (relative error < 2e-7).
#[inline(always)]
fn exp_neg(x: f32) -> f32 {
    let x = x.max(-87.0);
    // round to nearest by adding 1.5 * 2^23: the sum's low mantissa bits
    // hold the integer n, which also gives 2^n without a float-to-int cast
    const MAGIC: f32 = 12_582_912.0;
    let shifted = x * std::f32::consts::LOG2_E + MAGIC;
    let n = shifted - MAGIC;
    let r = x - n * std::f32::consts::LN_2;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    let ni = shifted.to_bits().wrapping_sub(MAGIC.to_bits());
    let scale = f32::from_bits(ni.wrapping_add(127) << 23);
    p * scale
}

#[inline(always)]
fn erf(x: f32) -> f32 {
    let a = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * a);
    let y = 1.0
        - (((((1.061_405_4 * t - 1.453_152_1) * t) + 1.421_413_8) * t - 0.284_496_74) * t
            + 0.254_829_6)
            * t
            * exp_neg(-a * a);
    y.copysign(x)
}

#[inline(always)]
fn gelu_scalar(x: f32) -> f32 {
    0.5 * x * (1.0 + erf(x * FRAC_1_SQRT_2))
}

/// The f32 GELU of one number, as the network kernels compute it (for the
/// policy bound's conformance tests).
pub fn gelu_f32_scalar(x: f32) -> f32 {
    gelu_scalar(x)
}

#[inline(always)]
fn gelu_grad_scalar(x: f32) -> f32 {
    let cdf = 0.5 * (1.0 + erf(x * FRAC_1_SQRT_2));
    let pdf = exp_neg(-0.5 * x * x) * 0.398_942_3;
    cdf + x * pdf
}

/// The three element kernels: GELU, its derivative, and GELU of x plus a
/// bias broadcast over rows.
#[derive(Clone, Copy)]
enum Kernel<'a> {
    Gelu,
    GeluGrad,
    BiasGelu(&'a [f32]),
}

/// Writes the kernel of every element of `src` into `dst` (same length),
/// uninitialized memory: the output is not zeroed first.
#[inline(always)]
fn kernel_into(k: Kernel, src: &[f32], dst: &mut [MaybeUninit<f32>]) {
    match k {
        Kernel::Gelu => {
            for (d, &x) in dst.iter_mut().zip(src) {
                d.write(gelu_scalar(x));
            }
        }
        Kernel::GeluGrad => {
            for (d, &x) in dst.iter_mut().zip(src) {
                d.write(gelu_grad_scalar(x));
            }
        }
        Kernel::BiasGelu(b) => {
            for (orow, xrow) in dst.chunks_mut(b.len()).zip(src.chunks(b.len())) {
                for ((o, &x), &bv) in orow.iter_mut().zip(xrow).zip(b) {
                    o.write(gelu_scalar(x + bv));
                }
            }
        }
    }
}

/// A kernel over `src`, compiled for AVX-512 or AVX2 when the CPU has them
/// (checked at run time), plain otherwise.
fn run_kernel(k: Kernel, src: &[f32]) -> Vec<f32> {
    let n = src.len();
    let mut out: Vec<f32> = Vec::with_capacity(n);
    let dst = &mut out.spare_capacity_mut()[..n];
    let mut done = false;
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f")]
        fn avx512(k: Kernel, src: &[f32], dst: &mut [MaybeUninit<f32>]) {
            kernel_into(k, src, dst)
        }
        #[target_feature(enable = "avx2,fma")]
        fn avx2(k: Kernel, src: &[f32], dst: &mut [MaybeUninit<f32>]) {
            kernel_into(k, src, dst)
        }
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above).
            unsafe { avx512(k, src, dst) };
            done = true;
        } else if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA (checked just above).
            unsafe { avx2(k, src, dst) };
            done = true;
        }
    }
    if !done {
        kernel_into(k, src, dst);
    }
    // SAFETY: kernel_into wrote all n elements: every kernel writes one
    // output per input, the bias kernel row by row with the last row possibly
    // short (a non-empty bias, checked by its caller).
    unsafe { out.set_len(n) };
    out
}

fn map_f32(storage: &CpuStorage, layout: &Layout, grad: bool) -> Result<(CpuStorage, Shape)> {
    let CpuStorage::F32(data) = storage else {
        candle_core::bail!("fast gelu: f32 only")
    };
    let Some((a, b)) = layout.contiguous_offsets() else {
        candle_core::bail!("fast gelu: contiguous input only")
    };
    Ok((
        CpuStorage::F32(run_kernel(
            if grad { Kernel::GeluGrad } else { Kernel::Gelu },
            &data[a..b],
        )),
        layout.shape().clone(),
    ))
}

impl CustomOp1 for FastGelu {
    fn name(&self) -> &'static str {
        "fast-gelu"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        map_f32(s, l, false)
    }
    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        let d = arg.contiguous()?.apply_op1_no_bwd(&FastGeluGrad)?;
        Ok(Some(grad.mul(&d)?))
    }
}

impl CustomOp1 for FastGeluGrad {
    fn name(&self) -> &'static str {
        "fast-gelu-grad"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        map_f32(s, l, true)
    }
}

/// GELU(x + b) for x `[n, h]` and a bias b `[h]` in one pass (one
/// allocation instead of two, one read of x instead of two).
struct BiasGelu;

impl CustomOp2 for BiasGelu {
    fn name(&self) -> &'static str {
        "bias-gelu"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (CpuStorage::F32(x), CpuStorage::F32(b)) = (s1, s2) else {
            candle_core::bail!("bias gelu: f32 only")
        };
        let (Some((x0, x1)), Some((b0, b1))) = (l1.contiguous_offsets(), l2.contiguous_offsets())
        else {
            candle_core::bail!("bias gelu: contiguous inputs only")
        };
        let h = b1 - b0;
        if h == 0 || l1.dims().last() != Some(&h) {
            candle_core::bail!("bias gelu: the bias must match the rows of x")
        }
        let out = run_kernel(Kernel::BiasGelu(&b[b0..b1]), &x[x0..x1]);
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }
    fn bwd(
        &self,
        x: &Tensor,
        b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let pre = x.broadcast_add(b)?.contiguous()?;
        let gx = grad.mul(&pre.apply_op1_no_bwd(&FastGeluGrad)?)?;
        let gb = gx.sum(0)?;
        Ok((Some(gx), Some(gb)))
    }
}

/// GELU(x + bias) with the bias broadcast over rows; fused on the CPU.
pub fn bias_gelu(x: &Tensor, bias: &Tensor) -> Result<Tensor> {
    if x.device().is_cpu() && x.dtype() == DType::F32 && x.rank() == 2 {
        x.contiguous()?.apply_op2(&bias.contiguous()?, BiasGelu)
    } else {
        x.broadcast_add(bias)?.gelu_erf()
    }
}

/// Exact GELU; the vectorized kernel on the CPU, candle's elsewhere.
pub fn gelu(x: &Tensor) -> Result<Tensor> {
    if x.device().is_cpu() && x.dtype() == DType::F32 {
        x.contiguous()?.apply_op1(FastGelu)
    } else {
        x.gelu_erf()
    }
}

/// One fully connected layer, PyTorch layout (`weight` is `[out, in]`).
pub struct Linear {
    pub weight: Var,
    pub bias: Var,
    /// Spectral normalization: the power-iteration vectors and the bound.
    sn: Option<SpectralNorm>,
}

struct SpectralNorm {
    u: Tensor,
    v: Tensor,
    bound: f64,
}

impl Linear {
    /// PyTorch's default initialization: U(-1/sqrt(in), 1/sqrt(in)) for
    /// weight and bias.
    pub fn new(inp: usize, out: usize, rng: &mut ChaCha8Rng, dev: &Device) -> Result<Linear> {
        let k = 1.0 / (inp as f32).sqrt();
        let w: Vec<f32> = (0..inp * out).map(|_| rng.random_range(-k..k)).collect();
        let b: Vec<f32> = (0..out).map(|_| rng.random_range(-k..k)).collect();
        Ok(Linear {
            weight: Var::from_tensor(&Tensor::from_vec(w, (out, inp), dev)?)?,
            bias: Var::from_tensor(&Tensor::from_vec(b, out, dev)?)?,
            sn: None,
        })
    }

    /// Turns on spectral normalization to `bound` (the layer's largest
    /// singular value), starting the power iteration from a seeded vector.
    fn normalize(&mut self, bound: f64, rng: &mut ChaCha8Rng) -> Result<()> {
        let (out, inp) = self.weight.dims2()?;
        let dev = self.weight.device().clone();
        let u: Vec<f32> = (0..out).map(|_| rng.random_range(-1.0..1.0)).collect();
        let u = unit(&Tensor::from_vec(u, (out, 1), &dev)?)?;
        let v = Tensor::zeros((inp, 1), DType::F32, &dev)?;
        self.sn = Some(SpectralNorm { u, v, bound });
        self.power_iteration(1)
    }

    /// `n` steps of the power iteration on the current weight (no gradient).
    fn power_iteration(&mut self, n: usize) -> Result<()> {
        let w = self.weight.as_tensor().detach();
        if let Some(sn) = &mut self.sn {
            for _ in 0..n {
                sn.v = unit(&w.t()?.matmul(&sn.u)?)?;
                sn.u = unit(&w.matmul(&sn.v)?)?;
            }
        }
        Ok(())
    }

    /// The weight the layer applies: `W * bound / sigma(W)` with
    /// `sigma = u^T W v` (gradient flows through W, not through u and v).
    pub fn effective_weight(&self, frozen: bool) -> Result<Tensor> {
        let w = if frozen {
            self.weight.as_tensor().detach()
        } else {
            self.weight.as_tensor().clone()
        };
        match &self.sn {
            None => Ok(w),
            Some(sn) => {
                let sigma = sn.u.t()?.matmul(&w)?.matmul(&sn.v)?; // [1, 1]
                let scale = (sigma.recip()? * sn.bound)?;
                w.broadcast_mul(&scale)
            }
        }
    }

    fn forward(&self, x: &Tensor, frozen: bool) -> Result<Tensor> {
        let (w, b) = self.params(frozen)?;
        x.matmul(&w.t()?)?.broadcast_add(&b)
    }

    /// GELU of the layer's output, bias and activation fused.
    fn forward_gelu(&self, x: &Tensor, frozen: bool) -> Result<Tensor> {
        let (w, b) = self.params(frozen)?;
        bias_gelu(&x.matmul(&w.t()?)?, &b)
    }

    fn params(&self, frozen: bool) -> Result<(Tensor, Tensor)> {
        let w = self.effective_weight(frozen)?;
        let b = if frozen {
            self.bias.as_tensor().detach()
        } else {
            self.bias.as_tensor().clone()
        };
        Ok((w, b))
    }
}

fn unit(x: &Tensor) -> Result<Tensor> {
    let n = x.sqr()?.sum_all()?.sqrt()?;
    x.broadcast_div(&(n + 1e-12)?)
}

/// A multilayer perceptron: `layers` hidden layers of `hidden` units with
/// GELU, and a linear output.
pub struct Mlp {
    pub layers: Vec<Linear>,
}

impl Mlp {
    pub fn new(
        inp: usize,
        hidden: usize,
        layers: usize,
        out: usize,
        rng: &mut ChaCha8Rng,
        dev: &Device,
    ) -> Result<Mlp> {
        let mut sizes = vec![inp];
        sizes.extend(std::iter::repeat_n(hidden, layers));
        sizes.push(out);
        let layers = sizes
            .windows(2)
            .map(|w| Linear::new(w[0], w[1], rng, dev))
            .collect::<Result<Vec<_>>>()?;
        Ok(Mlp { layers })
    }

    /// Spectral normalization on every layer, each to `bound^(1/n)` so the
    /// product of the layers' norms (the network's Lipschitz bound up to
    /// GELU's constant 1.13 per hidden layer) is `bound`.
    pub fn spectral_normalize(&mut self, bound: f64, rng: &mut ChaCha8Rng) -> Result<()> {
        let per = bound.powf(1.0 / self.layers.len() as f64);
        for l in &mut self.layers {
            l.normalize(per, rng)?;
        }
        Ok(())
    }

    pub fn is_normalized(&self) -> bool {
        self.layers.iter().any(|l| l.sn.is_some())
    }

    /// One power-iteration step per normalized layer (once per update, as
    /// PyTorch's `spectral_norm` does per training forward).
    pub fn power_iteration(&mut self, n: usize) -> Result<()> {
        for l in &mut self.layers {
            l.power_iteration(n)?;
        }
        Ok(())
    }

    /// Forward pass; `frozen` cuts the graph at the weights (gradients still
    /// flow to the input), so a loss through this network does not compute
    /// gradients for its parameters.
    pub fn forward(&self, x: &Tensor, frozen: bool) -> Result<Tensor> {
        let mut h = x.clone();
        let n = self.layers.len();
        for (i, l) in self.layers.iter().enumerate() {
            h = if i + 1 < n {
                l.forward_gelu(&h, frozen)?
            } else {
                l.forward(&h, frozen)?
            };
        }
        Ok(h)
    }

    /// Forward pass over every pair (state i, action j) without building
    /// the `[n_states * n_actions, in]` input: the first layer is split into
    /// its state and action columns, each multiplied once, and summed by
    /// broadcasting. Returns `[n_states * n_actions, out]`, state-major.
    pub fn forward_pairs(
        &self,
        states: &Tensor,
        actions: &Tensor,
        out_col: Option<usize>,
    ) -> Result<Tensor> {
        let (ns, ds) = states.dims2()?;
        let (na, _) = actions.dims2()?;
        let first = &self.layers[0];
        let w = first.effective_weight(true)?;
        let ws = w.narrow(1, 0, ds)?;
        let wa = w.narrow(1, ds, w.dim(1)? - ds)?;
        let hs = states.matmul(&ws.t()?)?; // [ns, h]
        let ha = actions.matmul(&wa.t()?)?; // [na, h], bias added with the GELU
        let hidden = hs.dim(1)?;
        let h = hs
            .unsqueeze(1)?
            .broadcast_add(&ha.unsqueeze(0)?)?
            .reshape((ns * na, hidden))?;
        let mut h = bias_gelu(&h, &first.bias.as_tensor().detach())?;
        let n = self.layers.len();
        for (i, l) in self.layers.iter().enumerate().skip(1) {
            if i + 1 < n {
                h = l.forward_gelu(&h, true)?;
            } else if let Some(c) = out_col {
                // only the output column asked for
                let w = l.effective_weight(true)?.narrow(0, c, 1)?;
                let b = l.bias.as_tensor().detach().narrow(0, c, 1)?;
                h = h.matmul(&w.t()?)?.broadcast_add(&b)?;
            } else {
                h = l.forward(&h, true)?;
            }
        }
        Ok(h)
    }

    pub fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|l| [l.weight.clone(), l.bias.clone()])
            .collect()
    }

    /// Named tensors for a checkpoint (`prefix.layers.i.weight` and
    /// `.bias`, plus the spectral-norm vectors `.u` and `.v`).
    pub fn named(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        for (i, l) in self.layers.iter().enumerate() {
            out.push((
                format!("{prefix}.layers.{i}.weight"),
                l.weight.as_tensor().clone(),
            ));
            out.push((
                format!("{prefix}.layers.{i}.bias"),
                l.bias.as_tensor().clone(),
            ));
            if let Some(sn) = &l.sn {
                out.push((format!("{prefix}.layers.{i}.u"), sn.u.clone()));
                out.push((format!("{prefix}.layers.{i}.v"), sn.v.clone()));
            }
        }
        out
    }

    /// Restores what [`Mlp::named`] wrote.
    pub fn load(
        &mut self,
        prefix: &str,
        t: &std::collections::HashMap<String, Tensor>,
    ) -> Result<()> {
        let get = |k: String| {
            t.get(&k)
                .cloned()
                .ok_or_else(|| candle_core::Error::Msg(format!("checkpoint lacks tensor {k}")))
        };
        for (i, l) in self.layers.iter_mut().enumerate() {
            let w = get(format!("{prefix}.layers.{i}.weight"))?;
            if w.dims() != l.weight.dims() {
                candle_core::bail!(
                    "checkpoint tensor {prefix}.layers.{i}.weight has shape {:?}, the network {:?}",
                    w.dims(),
                    l.weight.dims()
                );
            }
            l.weight.set(&w)?;
            l.bias.set(&get(format!("{prefix}.layers.{i}.bias"))?)?;
            if let Some(sn) = &mut l.sn {
                sn.u = get(format!("{prefix}.layers.{i}.u"))?;
                sn.v = get(format!("{prefix}.layers.{i}.v"))?;
            }
        }
        Ok(())
    }

    /// Sets this network's parameters to `(1 - tau) * self + tau * src`
    /// (Polyak averaging of a target network).
    pub fn polyak(&self, src: &Mlp, tau: f64) -> Result<()> {
        for (t, s) in self.vars().iter().zip(src.vars()) {
            let next = ((t.as_tensor() * (1.0 - tau))? + (s.as_tensor() * tau)?)?;
            t.set(&next)?;
        }
        Ok(())
    }

    /// A copy with its own parameters (for target networks).
    pub fn duplicate(&self) -> Result<Mlp> {
        let layers = self
            .layers
            .iter()
            .map(|l| {
                Ok(Linear {
                    weight: Var::from_tensor(&l.weight.as_tensor().copy()?)?,
                    bias: Var::from_tensor(&l.bias.as_tensor().copy()?)?,
                    sn: l.sn.as_ref().map(|sn| SpectralNorm {
                        u: sn.u.clone(),
                        v: sn.v.clone(),
                        bound: sn.bound,
                    }),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Mlp { layers })
    }

    /// The largest singular value of each layer's effective weight, by
    /// many power-iteration steps in f64 (for tests and reports).
    pub fn layer_norms(&self) -> Result<Vec<f64>> {
        self.layers
            .iter()
            .map(|l| {
                let w = l.effective_weight(true)?.to_dtype(DType::F64)?;
                let mut v = Tensor::ones((w.dim(1)?, 1), DType::F64, w.device())?;
                for _ in 0..500 {
                    v = unit(&w.t()?.matmul(&w.matmul(&v)?)?)?;
                }
                w.matmul(&v)?.sqr()?.sum_all()?.sqrt()?.to_scalar::<f64>()
            })
            .collect()
    }
}

/// Adam (no weight decay) whose moments are plain vectors, so a checkpoint
/// can save and restore them (candle-nn's AdamW keeps them private). One
/// pass per parameter over its numbers, instead of a dozen tensor ops.
pub struct Adam {
    vars: Vec<Var>,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    pub step: u64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

/// Adam's element update, `k` = [beta1, beta2, 1/(1 - beta1^t), 1/(1 -
/// beta2^t), lr, eps]; compiled for AVX-512 when the CPU has it (sqrt and
/// division are exactly rounded in every width, so the result is the same).
fn adam_update(theta: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32], k: [f32; 6]) {
    #[inline(always)]
    fn body(theta: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32], k: [f32; 6]) {
        let [b1, b2, c1, c2, lr, eps] = k;
        for (((t, m), v), &g) in theta.iter_mut().zip(m.iter_mut()).zip(v.iter_mut()).zip(g) {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *t -= lr * (*m * c1) / ((*v * c2).sqrt() + eps);
        }
    }
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f")]
        fn avx512(theta: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32], k: [f32; 6]) {
            body(theta, m, v, g, k)
        }
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F (checked just above).
            unsafe { avx512(theta, m, v, g, k) };
            return;
        }
    }
    body(theta, m, v, g, k)
}

impl Adam {
    pub fn new(vars: Vec<Var>, beta1: f64, beta2: f64) -> Result<Adam> {
        let m: Vec<Vec<f32>> = vars.iter().map(|v| vec![0.0; v.elem_count()]).collect();
        let v = m.clone();
        Ok(Adam {
            vars,
            m,
            v,
            step: 0,
            beta1,
            beta2,
            eps: 1e-8,
        })
    }

    /// One step with learning rate `lr`; parameters without a gradient in
    /// `grads` are left alone.
    pub fn step(&mut self, grads: &candle_core::backprop::GradStore, lr: f64) -> Result<()> {
        self.step += 1;
        let (b1, b2) = (self.beta1 as f32, self.beta2 as f32);
        let c1 = (1.0 / (1.0 - self.beta1.powi(self.step as i32))) as f32;
        let c2 = (1.0 / (1.0 - self.beta2.powi(self.step as i32))) as f32;
        let (lr, eps) = (lr as f32, self.eps as f32);
        for ((var, m), v) in self.vars.iter().zip(&mut self.m).zip(&mut self.v) {
            let Some(g) = grads.get(var) else { continue };
            let g: Vec<f32> = g.flatten_all()?.to_vec1()?;
            let mut theta: Vec<f32> = var.as_tensor().flatten_all()?.to_vec1()?;
            adam_update(&mut theta, m, v, &g, [b1, b2, c1, c2, lr, eps]);
            let t = Tensor::from_vec(theta, var.shape(), var.device())?;
            var.set(&t)?;
        }
        Ok(())
    }

    pub fn named(&self, prefix: &str) -> Result<Vec<(String, Tensor)>> {
        let mut out = Vec::new();
        for (i, ((m, v), var)) in self.m.iter().zip(&self.v).zip(&self.vars).enumerate() {
            let dev = var.device();
            out.push((
                format!("{prefix}.m.{i}"),
                Tensor::from_slice(m, var.shape(), dev)?,
            ));
            out.push((
                format!("{prefix}.v.{i}"),
                Tensor::from_slice(v, var.shape(), dev)?,
            ));
        }
        Ok(out)
    }

    pub fn load(
        &mut self,
        prefix: &str,
        t: &std::collections::HashMap<String, Tensor>,
        step: u64,
    ) -> Result<()> {
        for i in 0..self.m.len() {
            let get = |k: String| -> Result<Vec<f32>> {
                t.get(&k)
                    .ok_or_else(|| candle_core::Error::Msg(format!("checkpoint lacks tensor {k}")))?
                    .flatten_all()?
                    .to_vec1()
            };
            let (m, v) = (
                get(format!("{prefix}.m.{i}"))?,
                get(format!("{prefix}.v.{i}"))?,
            );
            if m.len() != self.m[i].len() || v.len() != self.v[i].len() {
                candle_core::bail!("checkpoint optimizer state {prefix}.{i} has the wrong size");
            }
            self.m[i] = m;
            self.v[i] = v;
        }
        self.step = step;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn fast_gelu_matches_candle_exact_gelu() {
        let xs: Vec<f32> = (-800..=800).map(|i| i as f32 * 0.01).collect();
        let t = Tensor::new(xs.as_slice(), &Device::Cpu).expect("tensor");
        let ours: Vec<f32> = gelu(&t).expect("gelu").to_vec1().expect("vec");
        let theirs: Vec<f32> = t.gelu_erf().expect("gelu").to_vec1().expect("vec");
        for (a, b) in ours.iter().zip(&theirs) {
            assert!((a - b).abs() < 2e-6, "{a} vs {b}");
        }
    }

    #[test]
    fn fast_gelu_gradient_matches_finite_differences() {
        for &x in &[-3.0f64, -1.0, -0.2, 0.0, 0.3, 1.5, 4.0] {
            let v = Var::new(&[x as f32], &Device::Cpu).expect("var");
            let y = gelu(v.as_tensor()).expect("gelu").sum_all().expect("sum");
            let g = y.backward().expect("backward");
            let got = g.get(&v).expect("grad").to_vec1::<f32>().expect("vec")[0] as f64;
            let f = |x: f64| 0.5 * x * (1.0 + libm_erf(x / std::f64::consts::SQRT_2));
            let fd = (f(x + 1e-5) - f(x - 1e-5)) / 2e-5;
            assert!((got - fd).abs() < 1e-5, "x={x}: {got} vs {fd}");
        }
    }

    /// erf in f64 by its Taylor series (|x| <= 3 needs ~40 terms).
    fn libm_erf(x: f64) -> f64 {
        if x.abs() > 5.0 {
            return x.signum();
        }
        let mut sum = 0.0;
        let mut term = x;
        for n in 0..200 {
            sum += term / (2 * n + 1) as f64;
            term *= -x * x / (n + 1) as f64;
        }
        sum * 2.0 / std::f64::consts::PI.sqrt()
    }

    #[test]
    fn fused_bias_gelu_matches_the_unfused_ops_and_their_gradients() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let dev = Device::Cpu;
        let xv: Vec<f32> = (0..5 * 7).map(|_| rng.random_range(-3.0..3.0)).collect();
        let bv: Vec<f32> = (0..7).map(|_| rng.random_range(-1.0..1.0)).collect();
        let x = Var::from_tensor(&Tensor::from_vec(xv, (5, 7), &dev).expect("t")).expect("v");
        let b = Var::from_tensor(&Tensor::from_vec(bv, 7, &dev).expect("t")).expect("v");
        let w =
            Tensor::from_vec((0..35).map(|i| (i as f32).sin()).collect(), (5, 7), &dev).expect("t");
        let fused = bias_gelu(x.as_tensor(), b.as_tensor()).expect("fused");
        let plain = x
            .as_tensor()
            .broadcast_add(b.as_tensor())
            .expect("add")
            .gelu_erf()
            .expect("gelu");
        let diff: f32 = (&fused - &plain)
            .expect("d")
            .abs()
            .expect("a")
            .max_all()
            .expect("m")
            .to_scalar()
            .expect("s");
        assert!(diff < 2e-6, "{diff}");
        let g1 = (fused * &w)
            .expect("m")
            .sum_all()
            .expect("s")
            .backward()
            .expect("b");
        let g2 = (plain * &w)
            .expect("m")
            .sum_all()
            .expect("s")
            .backward()
            .expect("b");
        let grad = |g: &candle_core::backprop::GradStore, v: &Var| -> Vec<f32> {
            g.get(v)
                .expect("g")
                .flatten_all()
                .expect("f")
                .to_vec1()
                .expect("v")
        };
        for v in [&x, &b] {
            let (a, c) = (grad(&g1, v), grad(&g2, v));
            for (p, q) in a.iter().zip(&c) {
                assert!((p - q).abs() < 1e-5, "{p} vs {q}");
            }
        }
    }

    #[test]
    fn spectral_norm_bounds_every_layer() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut net = Mlp::new(5, 32, 3, 4, &mut rng, &Device::Cpu).expect("mlp");
        net.spectral_normalize(2.0, &mut rng).expect("sn");
        // after the power iteration has converged, sigma(W_eff) = 2^(1/4)
        net.power_iteration(200).expect("pi");
        let per = 2f64.powf(0.25);
        for n in net.layer_norms().expect("norms") {
            assert!(n <= per * (1.0 + 1e-4), "{n} > {per}");
            assert!(n >= per * 0.999, "{n} should be close to {per}");
        }
    }

    #[test]
    fn pairs_forward_equals_the_plain_forward_on_the_concatenation() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let dev = Device::Cpu;
        let net = Mlp::new(5, 16, 2, 2, &mut rng, &dev).expect("mlp");
        let s: Vec<f32> = (0..3 * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f32> = (0..4 * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
        let st = Tensor::from_vec(s.clone(), (3, 3), &dev).expect("t");
        let at = Tensor::from_vec(a.clone(), (4, 2), &dev).expect("t");
        let pairs: Vec<f32> = net
            .forward_pairs(&st, &at, None)
            .expect("pairs")
            .flatten_all()
            .expect("flat")
            .to_vec1()
            .expect("vec");
        let mut cat = Vec::new();
        for i in 0..3 {
            for j in 0..4 {
                cat.extend_from_slice(&s[i * 3..i * 3 + 3]);
                cat.extend_from_slice(&a[j * 2..j * 2 + 2]);
            }
        }
        let plain: Vec<f32> = net
            .forward(&Tensor::from_vec(cat, (12, 5), &dev).expect("t"), true)
            .expect("fwd")
            .flatten_all()
            .expect("flat")
            .to_vec1()
            .expect("vec");
        for (x, y) in pairs.iter().zip(&plain) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
        let col1: Vec<f32> = net
            .forward_pairs(&st, &at, Some(1))
            .expect("pairs")
            .flatten_all()
            .expect("flat")
            .to_vec1()
            .expect("vec");
        for (i, x) in col1.iter().enumerate() {
            assert!((x - plain[2 * i + 1]).abs() < 1e-5);
        }
    }
}
