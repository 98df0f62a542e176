//! The 2D modes' passes: one full-screen triangle per picture, each mode a
//! fragment shader (`colormap.wgsl`, `bump.wgsl`, `water.wgsl`) after the
//! shared `field.wgsl`, and the overlay (`overlay.wgsl`) blended over it.

use phyxel::output::RenderMode;

use super::target::{Target, FORMAT};

pub(super) struct Pictures {
    modes: Vec<(RenderMode, wgpu::RenderPipeline)>,
    overlay: wgpu::RenderPipeline,
}

impl Pictures {
    pub(super) fn new(d: &wgpu::Device, layout: &wgpu::PipelineLayout, field: &str) -> Pictures {
        let modes = RenderMode::ALL
            .iter()
            .filter_map(|&mode| {
                let pass = match mode {
                    RenderMode::Colormap => include_str!("colormap.wgsl"),
                    RenderMode::Bump => include_str!("bump.wgsl"),
                    RenderMode::Water => include_str!("water.wgsl"),
                    RenderMode::Displacement => return None, // the mesh pass
                };
                let src = format!("{field}\n{pass}");
                let p = super::pipeline(d, layout, mode.name(), &src, ("vs_main", "fs_main"), FORMAT.into(), None);
                Some((mode, p))
            })
            .collect();
        let blended = wgpu::ColorTargetState {
            format: FORMAT,
            blend: Some(wgpu::BlendState::ALPHA_BLENDING),
            write_mask: wgpu::ColorWrites::ALL,
        };
        let src = format!("{field}\n{}", include_str!("overlay.wgsl"));
        let overlay = super::pipeline(d, layout, "overlay", &src, ("vs_main", "fs_overlay"), blended, None);
        Pictures { modes, overlay }
    }

    /// Draw `mode` (not the displacement), with the markers' overlay over it if asked.
    pub(super) fn draw(
        &self,
        enc: &mut wgpu::CommandEncoder,
        target: &Target,
        group: &wgpu::BindGroup,
        mode: RenderMode,
        overlay: bool,
    ) {
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(mode.name()),
            color_attachments: &[Some(super::clear(&target.view))],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        let p = &self.modes.iter().find(|(m, _)| *m == mode).expect("a pipeline per 2D mode").1;
        pass.set_pipeline(p);
        pass.set_bind_group(0, group, &[]);
        pass.draw(0..3, 0..1);
        if overlay {
            pass.set_pipeline(&self.overlay);
            pass.draw(0..3, 0..1);
        }
    }
}
