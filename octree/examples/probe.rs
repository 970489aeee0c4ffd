use octree::constraints::*;
use octree::model::*;
use octree::colour::*;
use octree::evaluate::*;
use std::time::Instant;
fn main() {
    let (set, _) = builtin("munsell").unwrap();
    let (set, _) = merge(vec![(set, ReadReport::default())]);
    let t = Instant::now();
    let m = Model::fit(&FitConfig::default(), &set, &|_, _, _| {}).unwrap();
    println!("fit {:.2}s", t.elapsed().as_secs_f64());
    let r = &m.data().report;
    println!("kept {} rejected {} metamers {} collisions {}", r.constraints_kept, r.rejected.len(), r.metamers.len(), r.rounding_collisions.len());
    println!("nodes {} leaves {} verts {} depth {:?}", m.tree().node_count(), m.tree().leaves().len(), m.tree().vertices().len(), m.tree().depth_histogram());
    let bytes = m.to_bytes().unwrap();
    println!("file {} bytes, cache {} bytes", bytes.len(), m.cache_bytes());
    let space = m.space();
    let fl11 = Colorimeter::new(&Illuminant::by_name("FL11").unwrap());
    let rt = round_trip(&m, space, 5000, 1);
    println!("roundtrip {:?} bounds {} {}", rt.delta_e2000, rt.min_reflectance, rt.max_reflectance);
    let c = continuity(&m, &fl11, 300, 1.0/1024.0, 2);
    println!("continuity {:?} at {:?}", c.delta_e2000, c.worst_at);
    let targets: Vec<Target> = set.iter().filter_map(|c| { let p = space.rgb(&c.reflectance); check_rgb(p.to_array()).ok()?; Some(Target{ name: &c.name, measured: &c.reflectance, rgb: p.to_array()}) }).collect();
    for rep in reproduction(&m, &targets, &[fl11.clone(), Colorimeter::new(&Illuminant::by_name("F2").unwrap()), Colorimeter::new(&Illuminant::by_name("A").unwrap())]) {
        println!("{} exact {:.4}/{:.4}/{} 8bit {:.4}/{:.4}/{} worst {}", rep.illuminant, rep.delta_e76.avg, rep.delta_e76.max, rep.delta_e76.above_1, rep.delta_e76_8bit.avg, rep.delta_e76_8bit.max, rep.delta_e76_8bit.above_1, rep.worst);
    }
}
