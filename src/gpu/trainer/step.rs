//! Recording one training step: the forward of every module the stage runs, the losses, and
//! the backward in reverse, walking `net::Architecture` (each dense chain is one
//! description both directions read).

use super::{Buffers, Layer, Module};
use crate::gpu::grad_ops::{
    copy_block, graph_conv_backward, graph_conv_forward, linear_backward, loss_grads, patch_sum,
    pool_backward, pool_forward, similarity_backward, GraphConvBuffers, GraphRows, LinearBackward,
    LossParams, Strided,
};
use crate::gpu::kernels::{params4, Kernel, Kernels, Program, LOSS_EXTRA};
use crate::gpu::ops::{gemm, Gemm};
use crate::net::{Act, Architecture, Chain, Config, Stage, CATEGORIES};
use std::collections::BTreeMap;

/// What recording one step needs.
pub(super) struct Step<'a> {
    pub(super) k: &'a Kernels,
    pub(super) d: &'a wgpu::Device,
    pub(super) cfg: &'a Config,
    pub(super) arch: &'a Architecture,
    pub(super) layers: &'a BTreeMap<String, Layer>,
    pub(super) bf: &'a Buffers,
    pub(super) b: usize,
    pub(super) rows: usize,
}

/// One dense layer of a chain: the layer, its input and output, its rows and activation.
struct Link<'a> {
    name: String,
    x: Strided<'a>,
    y: &'a wgpu::Buffer,
    rows: usize,
    act: Act,
}

impl<'a> Step<'a> {
    fn graph_rows(&self) -> GraphRows<'_> {
        GraphRows {
            row_patch: &self.bf.row_patch,
            row_adj: &self.bf.row_adj,
            row_off: &self.bf.row_off,
            rev_off: &self.bf.rev_off,
            rev: &self.bf.rev,
            rows: self.rows,
        }
    }

    /// `y = act(x Wᵀ + b)` for one link of a chain.
    fn dense(&self, pass: &mut Program, link: &Link) {
        let l = &self.layers[&link.name];
        gemm(
            self.k,
            self.d,
            pass,
            &Gemm {
                x: link.x.buf,
                x_stride: link.x.stride,
                x_off: link.x.off,
                k: l.spec.kp,
                w: &l.w,
                w_stride: l.spec.kp,
                w_off: 0,
                bias: Some(&l.b),
                u: None,
                y: link.y,
                y_stride: l.spec.out,
                y_off: 0,
                out: l.spec.out,
                rows: link.rows,
                act: link.act,
                slope: self.cfg.slope,
            },
            &self.bf.dummy,
        );
    }

    /// Backward of [`Self::dense`]: gradients into the layer's slots, dX into `dx`.
    fn dense_backward(
        &self,
        pass: &mut Program,
        link: &Link,
        dy: &wgpu::Buffer,
        dx: &wgpu::Buffer,
    ) {
        let l = &self.layers[&link.name];
        let lb = LinearBackward {
            x: link.x,
            v: link.y,
            y: link.y,
            dy,
            w: &l.w,
            dw: &l.gw,
            db: &l.gb,
            bias_cols: l.spec.out,
            dx: Some(dx),
            rows: link.rows,
            k: l.spec.kp,
            out: l.spec.out,
            act: link.act,
            slope: self.cfg.slope,
        };
        linear_backward(self.k, self.d, pass, &lb, &self.bf.lin);
    }

    /// The layers of `ch` applied in turn to `x0`, layer i writing `outs[i]`, each with its
    /// activation. The forward and the backward both walk this one description.
    fn chain<'b>(
        &self,
        ch: &Chain,
        x0: Strided<'b>,
        outs: Vec<&'b wgpu::Buffer>,
        rows: usize,
    ) -> Vec<Link<'b>> {
        assert_eq!(outs.len(), ch.layers.len(), "one output per layer");
        let mut x = x0;
        outs.into_iter()
            .zip(&ch.layers)
            .map(|(y, l)| {
                let (name, out, act) = (l.id.name(), l.out, l.act);
                let link = Link {
                    name,
                    x,
                    y,
                    rows,
                    act,
                };
                x = Strided::dense(y, out);
                link
            })
            .collect()
    }

    /// M_n's MLP: [F, pooled] → … → W^n (sigmoid).
    fn mn_chain(&self) -> Vec<Link<'a>> {
        let mn = &self.bf.mn;
        let x0 = Strided::dense(&mn.x, mn.xw);
        self.chain(&self.arch.mn_mlp, x0, mn.ys.iter().collect(), self.rows)
    }

    /// The classifier's FCs: pooled → … → q → logits (linear).
    fn cls_chain(&self) -> Vec<Link<'a>> {
        let (bf, cfg) = (self.bf, self.cfg);
        let x0 = Strided::dense(&bf.cls.pool, 2 * cfg.cls_gc[2]);
        let mut outs: Vec<&wgpu::Buffer> = bf.cls.ys.iter().collect();
        outs.push(&bf.logits);
        self.chain(&self.arch.cls_fc, x0, outs, self.b)
    }

    /// M_g's MLP: [F, q] → … → G.
    fn mg_chain(&self) -> Vec<Link<'a>> {
        let mg = &self.bf.mg;
        let x0 = Strided::dense(&mg.x, mg.xw);
        let outs = mg.ys[..self.cfg.mg_mlp.len()].iter().collect();
        self.chain(&self.arch.mg_mlp, x0, outs, self.rows)
    }

    /// The similarity FCs: σ → … → W^g (sigmoid).
    fn sim_chain(&self) -> Vec<Link<'a>> {
        let bf = self.bf;
        let x0 = Strided::dense(&bf.sim, self.cfg.n);
        let mut outs: Vec<&wgpu::Buffer> = bf.mg.ys[self.cfg.mg_mlp.len()..].iter().collect();
        outs.push(&bf.wg);
        self.chain(&self.arch.sim_fc, x0, outs, self.b)
    }

    fn forward_chain(&self, pass: &mut Program, chain: &[Link]) {
        for link in chain {
            self.dense(pass, link);
        }
    }

    /// Backward through `chain` from `dy`, the gradient of its last output. Layer i writes its
    /// dX into `ping[(len − i) % 2]` (never the buffer it reads), layer 0 into `out` when
    /// given; `also` (the same shape as the top layer's input) is added to the top layer's dX
    /// when that input feeds a second consumer. Returns the chain input's gradient.
    fn backward_chain<'b>(
        &self,
        pass: &mut Program,
        chain: &[Link],
        dy: &'b wgpu::Buffer,
        ping: &'b [wgpu::Buffer; 2],
        out: Option<&'b wgpu::Buffer>,
        also: Option<&wgpu::Buffer>,
    ) -> &'b wgpu::Buffer {
        let len = chain.len();
        let mut dy = dy;
        for (i, link) in chain.iter().enumerate().rev() {
            let dx = match out {
                Some(o) if i == 0 => o,
                _ => &ping[(len - i) % 2],
            };
            self.dense_backward(pass, link, dy, dx);
            if let (Some(extra), true) = (also, i + 1 == len) {
                let w = self.layers[&link.name].spec.kp;
                copy_block(
                    self.k,
                    self.d,
                    pass,
                    Strided::dense(extra, w),
                    Strided::dense(dx, w),
                    link.rows,
                    w,
                    true,
                    None,
                );
            }
            dy = dx;
        }
        dy
    }

    fn gc_buffers<'b>(
        &'b self,
        m: &'b Module,
        input: &'b wgpu::Buffer,
        i: usize,
    ) -> GraphConvBuffers<'b> {
        let off = m.offsets();
        let (x, kin) = if i == 0 {
            (Strided::dense(input, 8), 8)
        } else {
            (
                Strided {
                    buf: &m.x,
                    stride: m.xw,
                    off: off[i - 1],
                },
                m.widths()[i - 1],
            )
        };
        let l = &self.layers[&m.stack.layers[i].id.name()];
        GraphConvBuffers {
            x,
            kin,
            w2: &l.w,
            b2: &l.b,
            out: m.widths()[i],
            h: Strided {
                buf: &m.x,
                stride: m.xw,
                off: off[i],
            },
            pre: &m.pre[i],
            arg: &m.arg[i],
            sn: &self.bf.sn,
            slope: self.cfg.slope,
        }
    }

    /// The three GraphConvs, F = [h1, h2, h3] written into the first columns of X.
    fn gc_stack(&self, pass: &mut Program, m: &Module, input: &wgpu::Buffer) {
        let g = self.graph_rows();
        for i in 0..3 {
            graph_conv_forward(
                self.k,
                self.d,
                pass,
                &g,
                &self.gc_buffers(m, input, i),
                &self.bf.dummy,
            );
        }
    }

    /// Backward of [`Self::gc_stack`] from dF in the first columns of `m.dx`.
    fn gc_stack_backward(&self, pass: &mut Program, m: &Module, input: &wgpu::Buffer) {
        let g = self.graph_rows();
        let off = m.offsets();
        for i in (0..3).rev() {
            let mut l = self.gc_buffers(m, input, i);
            l.h = Strided {
                buf: &m.dx,
                stride: m.xw,
                off: off[i],
            };
            let p = &self.layers[&m.stack.layers[i].id.name()];
            let dx = (i > 0).then_some(&self.bf.tmp);
            graph_conv_backward(self.k, self.d, pass, &g, &l, &p.gw, &p.gb, dx, &self.bf.lin);
            if i > 0 {
                // dh_{i-1} = its slice of dF + this layer's dX.
                let w = m.widths()[i - 1];
                copy_block(
                    self.k,
                    self.d,
                    pass,
                    Strided::dense(&self.bf.tmp, w),
                    Strided {
                        buf: &m.dx,
                        stride: m.xw,
                        off: off[i - 1],
                    },
                    self.rows,
                    w,
                    true,
                    None,
                );
            }
        }
    }

    fn pool(&self, pass: &mut Program, m: &Module) {
        pool_forward(
            self.k,
            self.d,
            pass,
            &m.x,
            m.xw,
            m.offsets()[2],
            m.widths()[2],
            &self.bf.row_off,
            self.b,
            &m.pool,
            &m.parg,
        );
    }

    fn pool_backward(&self, pass: &mut Program, m: &Module, dg: &wgpu::Buffer) {
        pool_backward(
            self.k,
            self.d,
            pass,
            dg,
            &m.parg,
            m.widths()[2],
            &self.bf.row_patch,
            &self.bf.row_off,
            self.rows,
            &m.dx,
            m.xw,
            m.offsets()[2],
        );
    }

    /// Puts the per-patch `z` (`[B, zw]`) beside F in every row of X.
    fn broadcast(&self, pass: &mut Program, m: &Module, z: &wgpu::Buffer) {
        let zw = m.xw - m.fw();
        copy_block(
            self.k,
            self.d,
            pass,
            Strided::dense(z, zw),
            Strided {
                buf: &m.x,
                stride: m.xw,
                off: m.fw(),
            },
            self.rows,
            zw,
            false,
            Some(&self.bf.row_patch),
        );
    }

    pub(super) fn record(&self, pass: &mut Program, stage: Stage) {
        let need_mn = stage.runs_mn();
        let need_cls = stage.runs_cls();
        let need_mg = stage.runs_mg();
        if need_mn {
            self.forward_mn(pass);
        }
        if need_cls {
            self.forward_cls(pass);
        }
        if need_mg {
            self.forward_mg(pass);
        }
        self.losses(pass, stage);
        // Backward in reverse: M_g first, since it hands dq to the classifier.
        if need_mg {
            self.backward_mg(pass);
        }
        if need_cls {
            self.backward_cls(pass, need_mg);
        }
        if need_mn {
            self.backward_mn(pass);
        }
    }

    /// M_n forward: GraphConvs, pooling, the MLP to W^n.
    fn forward_mn(&self, pass: &mut Program) {
        let bf = self.bf;
        self.gc_stack(pass, &bf.mn, &bf.x8);
        self.pool(pass, &bf.mn);
        self.broadcast(pass, &bf.mn, &bf.mn.pool);
        self.forward_chain(pass, &self.mn_chain());
    }

    /// Classifier forward: GraphConvs, pooling, FCs to q and the logits.
    fn forward_cls(&self, pass: &mut Program) {
        let bf = self.bf;
        self.gc_stack(pass, &bf.cls, &bf.x8g);
        self.pool(pass, &bf.cls);
        self.forward_chain(pass, &self.cls_chain());
    }

    /// M_g forward: GraphConvs on [F, q], the MLP to G, similarity, FCs to W^g.
    fn forward_mg(&self, pass: &mut Program) {
        let (cfg, bf) = (self.cfg, self.bf);
        let (b, n) = (self.b, cfg.n);
        let mg = &bf.mg;
        self.gc_stack(pass, mg, &bf.x8g);
        self.broadcast(pass, mg, self.q());
        self.forward_chain(pass, &self.mg_chain());
        self.k.dispatch_1d(
            self.d,
            pass,
            Kernel::Similarity,
            &params4(b as u32, n as u32, cfg.d_g() as u32, 0),
            &[self.g(), &bf.row_off, &bf.sim],
            b * n,
        );
        self.forward_chain(pass, &self.sim_chain());
    }

    /// The category feature q (the classifier's last hidden layer).
    fn q(&self) -> &'a wgpu::Buffer {
        &self.bf.cls.ys[self.cfg.cls_fc.len() - 1]
    }

    /// M_g's per-row features G (its MLP's output).
    fn g(&self) -> &'a wgpu::Buffer {
        &self.bf.mg.ys[self.cfg.mg_mlp.len() - 1]
    }

    /// W^n per row (M_n's output).
    fn wn(&self) -> &'a wgpu::Buffer {
        &self.bf.mn.ys[self.cfg.mn_mlp.len()]
    }

    /// The losses of `stage` and their gradients at the network's outputs.
    fn losses(&self, pass: &mut Program, stage: Stage) {
        let bf = self.bf;
        let (b, n) = (self.b, self.cfg.n);
        let (w_mn, w_cls, w_norm) = stage.loss_weights();
        let lp = LossParams {
            patches: b as u32,
            n: n as u32,
            w_mn,
            w_cls,
            w_norm,
            inv_b: 1.0 / b as f32,
            p0: 0,
            p1: 0,
        };
        loss_grads(
            self.k,
            self.d,
            pass,
            &lp,
            self.wn(),
            &bf.wg,
            &bf.logits,
            &bf.row_targets,
            &bf.patch_targets,
            &bf.row_off,
            &bf.dwn,
            &bf.patch_out,
        );
    }

    /// The packed per-patch loss outputs (`loss_grads.wgsl`), from column `off`.
    fn patch_out(&self, off: usize) -> Strided<'a> {
        Strided {
            buf: &self.bf.patch_out,
            stride: self.cfg.n + LOSS_EXTRA,
            off,
        }
    }

    /// M_g backward from dW^g; leaves dq for the classifier.
    fn backward_mg(&self, pass: &mut Program) {
        let (cfg, bf) = (self.cfg, self.bf);
        let (b, rows, n) = (self.b, self.rows, cfg.n);
        let mg = &bf.mg;
        let dwg = Strided::dense(&bf.dwg, n);
        copy_block(
            self.k,
            self.d,
            pass,
            self.patch_out(0),
            dwg,
            b,
            n,
            false,
            None,
        );
        let dsim = self.backward_chain(pass, &self.sim_chain(), &bf.dwg, &bf.dp, None, None);
        similarity_backward(
            self.k,
            self.d,
            pass,
            dsim,
            self.g(),
            n,
            cfg.d_g(),
            &bf.row_patch,
            &bf.row_off,
            rows,
            &bf.dr[0],
        );
        // dr[0] holds dG; the chain's top layer writes dr[1] first, so nothing is overwritten.
        self.backward_chain(
            pass,
            &self.mg_chain(),
            &bf.dr[0],
            &bf.dr,
            Some(&mg.dx),
            None,
        );
        let dz = Strided {
            buf: &mg.dx,
            stride: mg.xw,
            off: mg.fw(),
        };
        patch_sum(
            self.k,
            self.d,
            pass,
            dz,
            cfg.q_width(),
            &bf.row_off,
            b,
            &bf.dq,
        );
        self.gc_stack_backward(pass, mg, &bf.x8g);
    }

    /// Classifier backward from the logits' gradient (plus dq from M_g in the joint stage:
    /// q feeds both the logits and M_g).
    fn backward_cls(&self, pass: &mut Program, joint: bool) {
        let bf = self.bf;
        let cls = &bf.cls;
        let dl = Strided::dense(&bf.dlogits, CATEGORIES);
        let lo = self.patch_out(self.cfg.n + LOSS_EXTRA - CATEGORIES);
        copy_block(
            self.k, self.d, pass, lo, dl, self.b, CATEGORIES, false, None,
        );
        let dq = joint.then_some(&bf.dq);
        let chain = self.cls_chain();
        self.backward_chain(pass, &chain, &bf.dlogits, &bf.dp, Some(&cls.dpool), dq);
        self.pool_backward(pass, cls, &cls.dpool);
        self.gc_stack_backward(pass, cls, &bf.x8g);
    }

    /// M_n backward from dW^n.
    fn backward_mn(&self, pass: &mut Program) {
        let (cfg, bf) = (self.cfg, self.bf);
        let mn = &bf.mn;
        self.backward_chain(pass, &self.mn_chain(), &bf.dwn, &bf.dr, Some(&mn.dx), None);
        // The pooled half of X: per-patch sums, then back through the pooling into h3.
        let dz = Strided {
            buf: &mn.dx,
            stride: mn.xw,
            off: mn.fw(),
        };
        patch_sum(
            self.k,
            self.d,
            pass,
            dz,
            2 * cfg.mn_gc[2],
            &bf.row_off,
            self.b,
            &mn.dpool,
        );
        self.pool_backward(pass, mn, &mn.dpool);
        self.gc_stack_backward(pass, mn, &bf.x8);
    }
}
