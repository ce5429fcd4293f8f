//! Object models: furniture and small objects built of cuboids, with thin parts and gaps where real
//! furniture has them (slatted chair backs, legs, open shelves, thin-legged side tables, wall shelves
//! of one thin board, lamp stands, foliage).
//!
//! A model is built in its own frame: origin at the centre of its footprint on the floor (or on the
//! surface it rests on), x across, y from back (-y, against a wall) to front (+y), z up.

use zing3d_geometry::nalgebra::{Point3, Vector3};

use crate::rng::Rng;
use crate::scene::{Material, Texture};

/// A part of a model, in the model's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Part {
    /// Centre.
    pub centre: Point3<f64>,
    /// Half extents.
    pub half: Vector3<f64>,
    /// Material.
    pub material: Material,
}

/// A flat top where small objects can rest, in the model's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// Centre of the usable area (x, y).
    pub centre: [f64; 2],
    /// Half size of the usable area (x, y).
    pub half: [f64; 2],
    /// Height of the top.
    pub z: f64,
}

/// A built model and its semantics.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Which kind of object.
    pub kind: Kind,
    /// Colour name.
    pub colour: String,
    /// Words for descriptions (material, shape).
    pub traits: Vec<String>,
    /// Parts.
    pub parts: Vec<Part>,
    /// Surfaces for small objects.
    pub surfaces: Vec<Surface>,
}

impl Model {
    /// Half extents of the footprint (x, y) and the height, from the parts.
    #[must_use]
    pub fn extent(&self) -> (Vector3<f64>, Vector3<f64>) {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in &self.parts {
            lo = lo.inf(&(p.centre.coords - p.half));
            hi = hi.sup(&(p.centre.coords + p.half));
        }
        (lo, hi)
    }
}

/// The kinds of objects the generator places.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[allow(missing_docs)]
pub enum Kind {
    Sofa,
    Armchair,
    CoffeeTable,
    Tv,
    TvStand,
    FloorLamp,
    Plant,
    Bookshelf,
    Books,
    PictureFrame,
    RemoteControl,
    Mug,
    Cup,
    Vase,
    Counter,
    Sink,
    Fridge,
    Stove,
    Microwave,
    Kettle,
    Bowl,
    Bed,
    Pillow,
    Nightstand,
    TableLamp,
    Wardrobe,
    AlarmClock,
    Toilet,
    Bathtub,
    BathroomSink,
    Towel,
    Mirror,
    TrashCan,
    Desk,
    OfficeChair,
    Monitor,
    Keyboard,
    Mouse,
    ComputerTower,
    FilingCabinet,
    DiningTable,
    DiningChair,
    Sideboard,
    ShoeRack,
    CoatRack,
    Bench,
    SideTable,
    WallShelf,
    SingleBed,
    KitchenTable,
    /// Placed only by a revisit (`zing3d synth --revisit`), as the object added between visits.
    CardboardBox,
}

/// The words for a kind: canonical label, synonyms, category and easily confused labels.
#[derive(Debug, Clone, Copy)]
pub struct Semantics {
    /// Canonical label.
    pub label: &'static str,
    /// Other names.
    pub synonyms: &'static [&'static str],
    /// VLM category.
    pub category: &'static str,
    /// Labels a model confuses it with.
    pub confusable: &'static [&'static str],
}

impl Kind {
    /// Label, synonyms, category and confusions.
    #[must_use]
    #[allow(clippy::too_many_lines)]
    pub fn semantics(self) -> Semantics {
        let s = |label, synonyms, category, confusable| Semantics { label, synonyms, category, confusable };
        match self {
            Self::Sofa => s("sofa", &["couch", "fabric sofa"][..], "furniture", &["armchair"][..]),
            Self::Armchair => s("armchair", &["lounge chair", "easy chair"], "furniture", &["sofa"]),
            Self::CoffeeTable => s("coffee table", &["low table", "table"], "furniture", &["side table"]),
            Self::Tv => s("tv", &["television", "flat-screen tv", "tv screen"], "electronics", &["monitor"]),
            Self::TvStand => s("tv stand", &["tv cabinet", "media console"], "furniture", &["cabinet"]),
            Self::FloorLamp => s("floor lamp", &["standing lamp", "lamp"], "decor", &["coat rack"]),
            Self::Plant => s("potted plant", &["plant", "houseplant"], "plant", &["vase"]),
            Self::Bookshelf => {
                s("bookshelf", &["bookcase", "shelf", "shelving unit"], "furniture", &["cabinet"])
            }
            Self::Books => s("books", &["row of books", "book", "stack of books"], "stationery", &["box"]),
            Self::PictureFrame => {
                s("picture frame", &["picture", "painting", "framed picture"], "decor", &["mirror"])
            }
            Self::RemoteControl => s("remote control", &["remote", "tv remote"], "electronics", &["phone"]),
            Self::Mug => s("mug", &["coffee mug", "ceramic mug"], "tableware", &["cup"]),
            Self::Cup => s("cup", &["drinking cup", "tumbler"], "tableware", &["mug"]),
            Self::Vase => s("vase", &["flower vase"], "decor", &["bottle"]),
            Self::Counter => {
                s("kitchen counter", &["counter", "countertop", "kitchen cabinet"], "furniture", &["cabinet"])
            }
            Self::Sink => s("sink", &["kitchen sink"], "fixture", &["basin"]),
            Self::Fridge => s("refrigerator", &["fridge"], "appliance", &["cabinet"]),
            Self::Stove => s("stove", &["cooker", "oven", "range"], "appliance", &["dishwasher"]),
            Self::Microwave => s("microwave", &["microwave oven"], "appliance", &["oven"]),
            Self::Kettle => s("kettle", &["electric kettle"], "appliance", &["coffee maker"]),
            Self::Bowl => s("bowl", &["fruit bowl"], "tableware", &["plate"]),
            Self::Bed => s("bed", &["double bed"], "furniture", &["sofa"]),
            Self::Pillow => s("pillow", &["cushion", "bed pillow"], "textile", &["blanket"]),
            Self::Nightstand => {
                s("nightstand", &["bedside table", "night table"], "furniture", &["cabinet", "side table"])
            }
            Self::TableLamp => s("table lamp", &["lamp", "bedside lamp", "desk lamp"], "decor", &["vase"]),
            Self::Wardrobe => s("wardrobe", &["closet", "armoire"], "furniture", &["cabinet"]),
            Self::AlarmClock => s("alarm clock", &["clock"], "electronics", &["radio"]),
            Self::Toilet => s("toilet", &["toilet bowl"], "fixture", &["sink"]),
            Self::Bathtub => s("bathtub", &["bath", "tub"], "fixture", &["shower"]),
            Self::BathroomSink => {
                s("bathroom sink", &["sink", "washbasin", "vanity"], "fixture", &["toilet"])
            }
            Self::Towel => s("towel", &["bath towel", "hand towel"], "textile", &["curtain"]),
            Self::Mirror => s("mirror", &["wall mirror"], "decor", &["picture frame"]),
            Self::TrashCan => s("trash can", &["bin", "wastebasket", "trash bin"], "container", &["bucket"]),
            Self::CardboardBox => {
                s("cardboard box", &["box", "moving box", "carton"], "container", &["crate"])
            }
            Self::Desk => {
                s("desk", &["office desk", "table", "writing desk"], "furniture", &["dining table"])
            }
            Self::OfficeChair => {
                s("office chair", &["chair", "desk chair", "swivel chair"], "furniture", &["armchair"])
            }
            Self::Monitor => s("computer monitor", &["monitor", "screen", "display"], "electronics", &["tv"]),
            Self::Keyboard => s("keyboard", &["computer keyboard"], "electronics", &["laptop"]),
            Self::Mouse => s("computer mouse", &["mouse"], "electronics", &["remote control"]),
            Self::ComputerTower => {
                s("computer tower", &["desktop computer", "pc", "computer case"], "electronics", &["speaker"])
            }
            Self::FilingCabinet => {
                s("filing cabinet", &["drawer unit", "cabinet"], "furniture", &["nightstand"])
            }
            Self::DiningTable => {
                s("dining table", &["table", "wooden table", "kitchen table"], "furniture", &["desk"])
            }
            Self::DiningChair => {
                s("dining chair", &["chair", "wooden chair", "slatted chair"], "furniture", &["office chair"])
            }
            Self::Sideboard => s("sideboard", &["buffet", "credenza", "cabinet"], "furniture", &["tv stand"]),
            Self::ShoeRack => s("shoe rack", &["shoe shelf", "rack"], "furniture", &["bookshelf"]),
            Self::CoatRack => s("coat rack", &["coat stand", "hat stand"], "furniture", &["floor lamp"]),
            Self::Bench => s("bench", &["hallway bench", "wooden bench"], "furniture", &["coffee table"]),
            Self::SideTable => s(
                "side table",
                &["end table", "small table", "table"],
                "furniture",
                &["nightstand", "coffee table"],
            ),
            Self::WallShelf => s(
                "wall shelf",
                &["shelf", "floating shelf", "wall-mounted shelf"],
                "furniture",
                &["bookshelf"],
            ),
            // The same label as a double bed: twin rooms hold two "bed"s.
            Self::SingleBed => s("bed", &["single bed", "twin bed"], "furniture", &["sofa"]),
            Self::KitchenTable => {
                s("kitchen table", &["table", "small table", "dining table"], "furniture", &["desk"])
            }
        }
    }

    /// Whether it hangs on a wall (pictures, mirrors, towels, wall shelves).
    #[must_use]
    pub fn on_wall(self) -> bool {
        matches!(self, Self::PictureFrame | Self::Mirror | Self::Towel | Self::WallShelf)
    }
}

/// Named colours: (name, linear albedo).
pub const COLOURS: [(&str, [f32; 3]); 12] = [
    ("white", [0.85, 0.85, 0.83]),
    ("black", [0.07, 0.07, 0.08]),
    ("grey", [0.42, 0.43, 0.45]),
    ("red", [0.65, 0.12, 0.1]),
    ("blue", [0.13, 0.25, 0.6]),
    ("green", [0.18, 0.45, 0.2]),
    ("yellow", [0.8, 0.7, 0.15]),
    ("brown", [0.4, 0.25, 0.13]),
    ("beige", [0.76, 0.68, 0.52]),
    ("orange", [0.85, 0.42, 0.1]),
    ("teal", [0.1, 0.48, 0.48]),
    ("pink", [0.85, 0.5, 0.6]),
];

/// Wood tones: (name, albedo).
const WOODS: [(&str, [f32; 3]); 4] = [
    ("light wooden", [0.7, 0.52, 0.32]),
    ("dark wooden", [0.3, 0.18, 0.1]),
    ("oak", [0.6, 0.45, 0.27]),
    ("walnut", [0.38, 0.24, 0.14]),
];

fn colour(name: &str) -> [f32; 3] {
    COLOURS.iter().find(|c| c.0 == name).map_or([0.5; 3], |c| c.1)
}

/// Collects parts: `b(x, y, z0, z1, hx, hy, material)` adds a box spanning heights z0..z1.
struct Parts(Vec<Part>);

impl Parts {
    #[allow(
        clippy::too_many_arguments,
        reason = "a box is x, y, two heights, two half widths and a material"
    )]
    fn b(&mut self, x: f64, y: f64, z0: f64, z1: f64, hx: f64, hy: f64, m: Material) {
        self.0.push(Part {
            centre: Point3::new(x, y, (z0 + z1) / 2.0),
            half: Vector3::new(hx, hy, ((z1 - z0) / 2.0).max(0.004)),
            material: m,
        });
    }

    /// Four legs of half width `t` at the corners of a `hx` x `hy` footprint, from 0 to `h`.
    fn legs(&mut self, hx: f64, hy: f64, t: f64, h: f64, m: Material) {
        for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
            self.b(sx * (hx - t), sy * (hy - t), 0.0, h, t, t, m);
        }
    }
}

/// Builds a model of `kind`. `palette` fixes the colour (identical chairs share one).
#[must_use]
#[allow(clippy::too_many_lines)]
pub fn build(kind: Kind, rng: &mut Rng, palette: Option<&str>) -> Model {
    let pick_colour = |rng: &mut Rng, options: &[&'static str]| -> String {
        palette.map_or_else(|| (*rng.pick(options)).to_string(), str::to_string)
    };
    let wood = *rng.pick(&WOODS);
    let wood_m = Material::new(wood.1, Texture::Wood);
    let metal = Material::new([0.55, 0.56, 0.58], Texture::Plain);
    let dark = Material::new([0.06, 0.06, 0.07], Texture::Plain);
    let mut p = Parts(Vec::new());
    let mut surfaces = Vec::new();
    let mut traits: Vec<String> = Vec::new();
    let col: String;
    match kind {
        Kind::Sofa | Kind::Armchair => {
            col = pick_colour(rng, &["grey", "blue", "beige", "green", "red", "brown"]);
            let fabric = Material::new(colour(&col), Texture::Fabric);
            let (hx, hy) = if kind == Kind::Sofa { (rng.range(0.85, 1.1), 0.45) } else { (0.42, 0.42) };
            p.legs(hx, hy, 0.03, 0.1, dark);
            p.b(0.0, 0.05, 0.1, 0.45, hx - 0.14, hy - 0.05, fabric);
            p.b(0.0, -hy + 0.1, 0.1, 0.85, hx, 0.1, fabric);
            p.b(-hx + 0.07, 0.05, 0.1, 0.62, 0.07, hy - 0.05, fabric);
            p.b(hx - 0.07, 0.05, 0.1, 0.62, 0.07, hy - 0.05, fabric);
            traits.push("upholstered fabric".into());
        }
        Kind::CoffeeTable | Kind::Bench => {
            col = wood.0.into();
            let (hx, hy, h) = if kind == Kind::Bench { (0.6, 0.2, 0.45) } else { (0.5, 0.28, 0.44) };
            p.legs(hx, hy, 0.025, h - 0.04, wood_m);
            p.b(0.0, 0.0, h - 0.04, h, hx, hy, wood_m);
            surfaces.push(Surface { centre: [0.0, 0.0], half: [hx - 0.08, hy - 0.06], z: h });
            traits.push("wooden, on four legs".into());
        }
        Kind::DiningTable | Kind::KitchenTable | Kind::Desk => {
            col = if kind == Kind::Desk {
                pick_colour(rng, &["white", "black", "grey"])
            } else {
                wood.0.into()
            };
            let top = if kind == Kind::Desk { Material::new(colour(&col), Texture::Plain) } else { wood_m };
            let (hx, hy) = match kind {
                Kind::Desk => (0.7, 0.35),
                Kind::KitchenTable => (0.45, 0.4),
                _ => (rng.range(0.75, 0.9), 0.45),
            };
            p.legs(hx, hy, 0.03, 0.72, if kind == Kind::Desk { metal } else { wood_m });
            p.b(0.0, 0.0, 0.72, 0.76, hx, hy, top);
            surfaces.push(Surface { centre: [0.0, 0.0], half: [hx - 0.1, hy - 0.08], z: 0.76 });
            traits.push(if kind == Kind::Desk {
                "on metal legs".into()
            } else {
                "wooden, on four legs".into()
            });
        }
        Kind::DiningChair => {
            col = palette.map_or_else(|| wood.0.to_string(), str::to_string);
            // The table's colour: a named colour, or its wood (so the colour word is the albedo's).
            let m = if let Some(w) = WOODS.iter().find(|w| w.0 == col) {
                Material::new(w.1, Texture::Wood)
            } else if palette.is_some() && COLOURS.iter().any(|c| c.0 == col) {
                Material::new(colour(&col), Texture::Wood)
            } else {
                wood_m
            };
            let (hx, hy) = (0.22, 0.22);
            p.legs(hx, hy, 0.02, 0.45, m);
            p.b(0.0, 0.0, 0.45, 0.49, hx, hy, m);
            // The back: two posts, a top rail and vertical slats with gaps between them.
            for sx in [-1.0, 1.0] {
                p.b(sx * (hx - 0.02), -hy + 0.02, 0.49, 0.95, 0.02, 0.02, m);
            }
            p.b(0.0, -hy + 0.02, 0.87, 0.95, hx, 0.02, m);
            for i in 0..3 {
                let x = -0.1 + 0.1 * f64::from(i);
                p.b(x, -hy + 0.02, 0.49, 0.87, 0.015, 0.012, m);
            }
            traits.push("slatted back, four legs".into());
        }
        Kind::OfficeChair => {
            col = pick_colour(rng, &["black", "grey", "blue"]);
            let m = Material::new(colour(&col), Texture::Fabric);
            p.b(0.0, 0.0, 0.0, 0.05, 0.3, 0.025, dark);
            p.b(0.0, 0.0, 0.0, 0.05, 0.025, 0.3, dark);
            p.b(0.0, 0.0, 0.05, 0.45, 0.025, 0.025, metal);
            p.b(0.0, 0.0, 0.45, 0.52, 0.24, 0.24, m);
            p.b(0.0, -0.22, 0.52, 0.62, 0.02, 0.02, metal);
            p.b(0.0, -0.23, 0.62, 1.05, 0.22, 0.03, m);
            traits.push("swivel base on wheels".into());
        }
        Kind::Tv | Kind::Monitor => {
            col = "black".into();
            let screen = Material::new([0.04, 0.05, 0.07], Texture::Screen);
            let (hx, h0, h1) =
                if kind == Kind::Tv { (rng.range(0.5, 0.65), 0.08, 0.75) } else { (0.27, 0.12, 0.45) };
            p.b(0.0, 0.0, 0.0, 0.02, hx * 0.35, 0.1, dark);
            p.b(0.0, -0.03, 0.02, h0 + 0.05, 0.025, 0.02, dark);
            p.b(0.0, -0.03, h0, h1, hx, 0.025, screen);
            traits.push("flat screen on a stand".into());
        }
        Kind::TvStand | Kind::Sideboard | Kind::ShoeRack => {
            col = if kind == Kind::ShoeRack { "black".into() } else { wood.0.into() };
            let m = if kind == Kind::ShoeRack { dark } else { wood_m };
            let (hx, hy, h) = match kind {
                Kind::TvStand => (0.7, 0.2, 0.5),
                Kind::Sideboard => (0.75, 0.22, 0.85),
                _ => (0.4, 0.15, 0.5),
            };
            p.b(-hx + 0.01, 0.0, 0.0, h, 0.01, hy, m);
            p.b(hx - 0.01, 0.0, 0.0, h, 0.01, hy, m);
            p.b(0.0, 0.0, h - 0.02, h, hx, hy, m);
            p.b(0.0, 0.0, 0.04, 0.06, hx - 0.02, hy, m);
            p.b(0.0, 0.0, h * 0.5, h * 0.5 + 0.02, hx - 0.02, hy, m);
            if kind != Kind::ShoeRack {
                p.b(0.0, -hy + 0.01, 0.0, h, hx, 0.01, m);
                // Doors on half of the front.
                p.b(-hx / 2.0, hy - 0.01, 0.06, h - 0.02, hx / 2.0 - 0.02, 0.01, m);
            }
            surfaces.push(Surface { centre: [0.0, 0.0], half: [hx - 0.1, hy - 0.06], z: h });
            traits.push("open shelves".into());
        }
        Kind::Bookshelf => {
            col = pick_colour(rng, &["white", "brown", "black"]);
            let m = if col == "brown" { wood_m } else { Material::new(colour(&col), Texture::Plain) };
            let (hx, hy, h) = (0.45, 0.16, 1.8);
            p.b(-hx + 0.01, 0.0, 0.0, h, 0.01, hy, m);
            p.b(hx - 0.01, 0.0, 0.0, h, 0.01, hy, m);
            for i in 0..5 {
                let z = 0.05 + f64::from(i) * 0.43;
                p.b(0.0, 0.0, z, z + 0.02, hx - 0.02, hy, m);
                if i < 4 {
                    surfaces.push(Surface { centre: [0.0, 0.0], half: [hx - 0.12, hy - 0.12], z: z + 0.02 });
                }
            }
            traits.push("open, no back panel".into());
        }
        Kind::Books => {
            col = "multicoloured".into();
            let n = 6 + rng.below(6);
            let mut x = -0.012 * n as f64;
            for _ in 0..n {
                let w = rng.range(0.008, 0.016);
                let h = rng.range(0.18, 0.26);
                let c = rng.pick(&COLOURS).1;
                p.b(x + w, 0.0, 0.0, h, w, 0.08, Material::new(c, Texture::Spines));
                x += 2.0 * w + 0.002;
            }
            traits.push("standing upright".into());
        }
        Kind::PictureFrame | Kind::Mirror => {
            col = if kind == Kind::Mirror {
                "silver".into()
            } else {
                pick_colour(rng, &["black", "white", "brown"])
            };
            let frame = Material::new(
                if kind == Kind::Mirror { [0.6, 0.6, 0.62] } else { colour(&col) },
                Texture::Plain,
            );
            let (hx, hz) =
                if kind == Kind::Mirror { (0.3, 0.4) } else { (rng.range(0.25, 0.4), rng.range(0.18, 0.3)) };
            p.b(0.0, 0.0, 0.0, 2.0 * hz, hx, 0.015, frame);
            let inner = if kind == Kind::Mirror {
                Material::new([0.7, 0.75, 0.8], Texture::Screen)
            } else {
                Material::new(rng.pick(&COLOURS).1, Texture::Leaves)
            };
            p.b(0.0, 0.017, 0.04, 2.0 * hz - 0.04, hx - 0.04, 0.003, inner);
            traits.push(if kind == Kind::Mirror {
                "rectangular".into()
            } else {
                "hanging on the wall".into()
            });
        }
        Kind::Towel => {
            col = pick_colour(rng, &["white", "blue", "pink", "yellow"]);
            p.b(0.0, 0.0, 0.0, 0.55, 0.25, 0.02, Material::new(colour(&col), Texture::Fabric));
            traits.push("hanging on a hook".into());
        }
        Kind::RemoteControl | Kind::Mouse => {
            col = pick_colour(rng, &["black", "grey", "white"]);
            let m = Material::new(colour(&col), Texture::Plain);
            if kind == Kind::Mouse {
                p.b(0.0, 0.0, 0.0, 0.035, 0.03, 0.055, m);
            } else {
                p.b(0.0, 0.0, 0.0, 0.02, 0.025, 0.09, m);
            }
            traits.push("small".into());
        }
        Kind::Mug | Kind::Cup => {
            col = pick_colour(rng, &["white", "red", "blue", "yellow", "green"]);
            let m = Material::new(colour(&col), Texture::Plain);
            if kind == Kind::Mug {
                p.b(0.0, 0.0, 0.0, 0.1, 0.04, 0.04, m);
                p.b(0.052, 0.0, 0.02, 0.08, 0.012, 0.008, m);
                traits.push("ceramic, with a handle".into());
            } else {
                p.b(0.0, 0.0, 0.0, 0.06, 0.03, 0.03, m);
                p.b(0.0, 0.0, 0.06, 0.12, 0.037, 0.037, m);
                traits.push("tall, no handle".into());
            }
        }
        Kind::Vase | Kind::Bowl | Kind::Kettle | Kind::AlarmClock => {
            col = pick_colour(rng, &["white", "blue", "green", "black", "red", "teal"]);
            let m = Material::new(colour(&col), Texture::Plain);
            match kind {
                Kind::Vase => {
                    p.b(0.0, 0.0, 0.0, 0.2, 0.06, 0.06, m);
                    p.b(0.0, 0.0, 0.2, 0.3, 0.035, 0.035, m);
                }
                Kind::Bowl => {
                    p.b(0.0, 0.0, 0.0, 0.02, 0.06, 0.06, m);
                    p.b(0.0, 0.0, 0.02, 0.08, 0.1, 0.1, m);
                }
                Kind::Kettle => {
                    p.b(0.0, 0.0, 0.0, 0.02, 0.1, 0.1, dark);
                    p.b(0.0, 0.0, 0.02, 0.22, 0.08, 0.08, m);
                    p.b(0.0, -0.09, 0.1, 0.24, 0.015, 0.02, m);
                }
                _ => p.b(0.0, 0.0, 0.0, 0.09, 0.06, 0.035, m),
            }
            traits.push("small".into());
        }
        Kind::Counter => {
            col = pick_colour(rng, &["white", "grey", "blue", "green"]);
            let m = Material::new(colour(&col), Texture::Plain);
            let hx = rng.range(0.9, 1.2);
            p.b(0.0, 0.0, 0.1, 0.86, hx, 0.28, m);
            p.b(0.0, 0.02, 0.0, 0.1, hx, 0.26, dark);
            p.b(0.0, 0.0, 0.86, 0.9, hx, 0.3, Material::new([0.5, 0.48, 0.45], Texture::Tiles));
            surfaces.push(Surface { centre: [0.0, 0.0], half: [hx - 0.15, 0.18], z: 0.9 });
            traits.push("with cupboards below".into());
        }
        Kind::Sink | Kind::BathroomSink => {
            col = "white".into();
            let m = Material::new([0.88, 0.88, 0.9], Texture::Plain);
            if kind == Kind::BathroomSink {
                p.b(0.0, 0.0, 0.0, 0.78, 0.3, 0.22, Material::new(wood.1, Texture::Wood));
                p.b(0.0, 0.0, 0.78, 0.86, 0.3, 0.23, m);
                p.b(0.0, -0.19, 0.86, 1.06, 0.015, 0.015, metal);
            } else {
                for (x, y, hx, hy) in [
                    (0.0, 0.18, 0.25, 0.02),
                    (0.0, -0.18, 0.25, 0.02),
                    (0.23, 0.0, 0.02, 0.16),
                    (-0.23, 0.0, 0.02, 0.16),
                ] {
                    p.b(x, y, 0.0, 0.04, hx, hy, m);
                }
                p.b(0.0, -0.16, 0.0, 0.3, 0.015, 0.015, metal);
                p.b(0.0, -0.1, 0.27, 0.3, 0.015, 0.07, metal);
            }
            traits.push("with a tap".into());
        }
        Kind::Fridge
        | Kind::Wardrobe
        | Kind::FilingCabinet
        | Kind::Stove
        | Kind::Microwave
        | Kind::ComputerTower => {
            let (hx, hy, h, opts): (f64, f64, f64, &[&str]) = match kind {
                Kind::Fridge => (0.35, 0.33, 1.8, &["white", "grey", "black"]),
                Kind::Wardrobe => (0.6, 0.3, 2.0, &["white", "brown", "grey"]),
                Kind::FilingCabinet => (0.22, 0.3, 0.7, &["grey", "black", "white"]),
                Kind::Stove => (0.3, 0.3, 0.9, &["white", "black", "grey"]),
                Kind::Microwave => (0.25, 0.18, 0.3, &["black", "white", "grey"]),
                _ => (0.1, 0.22, 0.45, &["black", "grey", "white"]),
            };
            col = pick_colour(rng, opts);
            let m = Material::new(colour(&col), if col == "brown" { Texture::Wood } else { Texture::Plain });
            p.b(0.0, 0.0, 0.0, h, hx, hy, m);
            match kind {
                Kind::Stove => {
                    for (x, y) in [(-0.14, -0.12), (0.14, -0.12), (-0.14, 0.12), (0.14, 0.12)] {
                        p.b(x, y, h, h + 0.015, 0.08, 0.08, dark);
                    }
                    p.b(0.0, hy + 0.005, 0.15, 0.6, hx - 0.05, 0.005, dark);
                }
                Kind::Microwave => p.b(-0.05, hy + 0.004, 0.04, h - 0.04, hx - 0.12, 0.004, dark),
                _ => p.b(hx * 0.6, hy + 0.01, h * 0.4, h * 0.6, 0.012, 0.012, metal),
            }
            traits.push(if kind == Kind::Wardrobe { "tall, with doors".into() } else { "boxy".into() });
        }
        Kind::FloorLamp | Kind::TableLamp | Kind::CoatRack => {
            col = pick_colour(rng, &["white", "beige", "black", "grey"]);
            let shade = Material::new(colour(&col), Texture::Fabric);
            let (base, pole, h) = match kind {
                Kind::FloorLamp => (0.15, 0.015, 1.5),
                Kind::TableLamp => (0.07, 0.01, 0.3),
                _ => (0.22, 0.02, 1.75),
            };
            if kind == Kind::CoatRack {
                p.b(0.0, 0.0, 0.0, 0.03, base, 0.02, dark);
                p.b(0.0, 0.0, 0.0, 0.03, 0.02, base, dark);
                p.b(0.0, 0.0, 0.0, h, pole, pole, wood_m);
                for (x, y) in [(0.1, 0.0), (-0.1, 0.0), (0.0, 0.1), (0.0, -0.1)] {
                    p.b(
                        x / 2.0,
                        y / 2.0,
                        h - 0.1,
                        h - 0.08,
                        0.06f64.max(x.abs() / 2.0),
                        0.01f64.max(y.abs() / 2.0),
                        wood_m,
                    );
                }
            } else {
                p.b(0.0, 0.0, 0.0, 0.03, base, base, dark);
                p.b(0.0, 0.0, 0.03, h, pole, pole, metal);
                let r = if kind == Kind::FloorLamp { 0.2 } else { 0.12 };
                p.b(0.0, 0.0, h - 0.05, h + r * 1.3, r, r, shade);
            }
            traits.push("on a thin stand".into());
        }
        Kind::Plant => {
            col = "green".into();
            let pot = Material::new(
                colour(rng.pick::<&str>(&["white", "brown", "grey", "orange"])),
                Texture::Plain,
            );
            let (ph, big) = if rng.chance(0.5) { (0.3, true) } else { (0.12, false) };
            let s: f64 = if big { 1.0 } else { 0.35 };
            p.b(0.0, 0.0, 0.0, ph, 0.15 * s.max(0.5), 0.15 * s.max(0.5), pot);
            for _ in 0..5 {
                let g = [0.1 + rng.unit() as f32 * 0.1, 0.35 + rng.unit() as f32 * 0.2, 0.1];
                let (x, y) = (rng.range(-0.15, 0.15) * s, rng.range(-0.15, 0.15) * s);
                let z = ph + rng.range(0.0, 0.5) * s;
                p.b(
                    x,
                    y,
                    z,
                    z + rng.range(0.15, 0.35) * s,
                    rng.range(0.06, 0.14) * s,
                    rng.range(0.06, 0.14) * s,
                    Material::new(g, Texture::Leaves),
                );
            }
            traits.push(if big { "large, leafy".into() } else { "small, leafy".into() });
        }
        Kind::Bed | Kind::SingleBed => {
            col = pick_colour(rng, &["white", "blue", "grey", "beige"]);
            let sheet = Material::new(colour(&col), Texture::Fabric);
            let (hx, hy) = if kind == Kind::Bed { (0.8, 0.95) } else { (0.45, 0.97) };
            p.legs(hx, hy, 0.04, 0.3, wood_m);
            p.b(0.0, 0.0, 0.25, 0.32, hx, hy, wood_m);
            p.b(0.0, 0.0, 0.32, 0.55, hx - 0.03, hy - 0.03, sheet);
            p.b(0.0, -hy + 0.03, 0.0, 1.1, hx, 0.03, wood_m);
            // Room for a pillow across the head end.
            surfaces.push(Surface { centre: [0.0, -hy + 0.35], half: [(hx - 0.3).max(0.25), 0.1], z: 0.55 });
            traits.push(if kind == Kind::Bed {
                "double, with a wooden headboard".into()
            } else {
                "single, with a wooden headboard".into()
            });
        }
        Kind::SideTable => {
            // A small table on four thin legs (2.4 cm) with a thin top and a thin lower board.
            col = pick_colour(rng, &["black", "white", "brown"]);
            let m = if col == "brown" { wood_m } else { Material::new(colour(&col), Texture::Plain) };
            let (hx, hy, h) = (0.22, 0.22, 0.55);
            p.legs(hx, hy, 0.012, h - 0.02, m);
            p.b(0.0, 0.0, h - 0.02, h, hx, hy, m);
            p.b(0.0, 0.0, 0.15, 0.165, hx - 0.012, hy - 0.012, m);
            surfaces.push(Surface { centre: [0.0, 0.0], half: [hx - 0.07, hy - 0.07], z: h });
            traits.push("on thin legs, with a lower board".into());
        }
        Kind::WallShelf => {
            // One thin board (2.5 cm) on two thin brackets, hanging on a wall.
            col = pick_colour(rng, &["white", "brown", "black"]);
            let m = if col == "brown" { wood_m } else { Material::new(colour(&col), Texture::Plain) };
            let (hx, hy) = (rng.range(0.35, 0.45), 0.11);
            for sx in [-1.0, 1.0] {
                p.b(sx * (hx - 0.1), -0.015, 0.0, 0.15, 0.008, hy - 0.015, metal);
            }
            p.b(0.0, 0.0, 0.15, 0.175, hx, hy, m);
            surfaces.push(Surface { centre: [0.0, 0.0], half: [hx - 0.06, hy - 0.05], z: 0.175 });
            traits.push("one thin board on brackets".into());
        }
        Kind::Pillow => {
            col = pick_colour(rng, &["white", "blue", "yellow", "grey"]);
            p.b(0.0, 0.0, 0.0, 0.12, 0.25, 0.15, Material::new(colour(&col), Texture::Fabric));
            traits.push("soft".into());
        }
        Kind::Nightstand => {
            col = wood.0.into();
            p.legs(0.22, 0.2, 0.02, 0.15, wood_m);
            p.b(0.0, 0.0, 0.15, 0.55, 0.22, 0.2, wood_m);
            surfaces.push(Surface { centre: [0.0, 0.0], half: [0.12, 0.1], z: 0.55 });
            traits.push("with a drawer".into());
        }
        Kind::Toilet => {
            col = "white".into();
            let m = Material::new([0.9, 0.9, 0.92], Texture::Plain);
            p.b(0.0, 0.05, 0.0, 0.4, 0.19, 0.26, m);
            p.b(0.0, -0.22, 0.4, 0.8, 0.2, 0.09, m);
            traits.push("ceramic".into());
        }
        Kind::Bathtub => {
            col = "white".into();
            let m = Material::new([0.9, 0.9, 0.92], Texture::Plain);
            let (hx, hy) = (0.8, 0.37);
            p.b(0.0, 0.0, 0.0, 0.08, hx, hy, m);
            p.b(0.0, -hy + 0.04, 0.08, 0.55, hx, 0.04, m);
            p.b(0.0, hy - 0.04, 0.08, 0.55, hx, 0.04, m);
            p.b(-hx + 0.04, 0.0, 0.08, 0.55, 0.04, hy - 0.08, m);
            p.b(hx - 0.04, 0.0, 0.08, 0.55, 0.04, hy - 0.08, m);
            traits.push("enamel".into());
        }
        Kind::TrashCan => {
            col = pick_colour(rng, &["grey", "black", "white", "blue"]);
            let m = Material::new(colour(&col), Texture::Plain);
            p.b(0.0, 0.0, 0.0, 0.35, 0.12, 0.12, m);
            traits.push("plastic".into());
        }
        Kind::CardboardBox => {
            col = "brown".into();
            let (hx, hy, h) = (rng.range(0.17, 0.25), rng.range(0.15, 0.22), rng.range(0.3, 0.45));
            p.b(0.0, 0.0, 0.0, h, hx, hy, Material::new([0.55, 0.4, 0.25], Texture::Plain));
            traits.push("taped".into());
        }
        Kind::Keyboard => {
            col = pick_colour(rng, &["black", "white", "grey"]);
            p.b(0.0, 0.0, 0.0, 0.025, 0.22, 0.07, Material::new(colour(&col), Texture::Tiles));
            traits.push("full-size".into());
        }
    }
    Model { kind, colour: col, traits, parts: p.0, surfaces }
}

/// Labels easily confused with a canonical label (from the kind that has it).
#[must_use]
pub fn confusable_of(label: &str) -> &'static [&'static str] {
    ALL_KINDS.iter().map(|k| k.semantics()).find(|s| s.label == label).map_or(&[], |s| s.confusable)
}

/// Every kind.
pub const ALL_KINDS: [Kind; 51] = [
    Kind::Sofa,
    Kind::Armchair,
    Kind::CoffeeTable,
    Kind::Tv,
    Kind::TvStand,
    Kind::FloorLamp,
    Kind::Plant,
    Kind::Bookshelf,
    Kind::Books,
    Kind::PictureFrame,
    Kind::RemoteControl,
    Kind::Mug,
    Kind::Cup,
    Kind::Vase,
    Kind::Counter,
    Kind::Sink,
    Kind::Fridge,
    Kind::Stove,
    Kind::Microwave,
    Kind::Kettle,
    Kind::Bowl,
    Kind::Bed,
    Kind::Pillow,
    Kind::Nightstand,
    Kind::TableLamp,
    Kind::Wardrobe,
    Kind::AlarmClock,
    Kind::Toilet,
    Kind::Bathtub,
    Kind::BathroomSink,
    Kind::Towel,
    Kind::Mirror,
    Kind::TrashCan,
    Kind::Desk,
    Kind::OfficeChair,
    Kind::Monitor,
    Kind::Keyboard,
    Kind::Mouse,
    Kind::ComputerTower,
    Kind::FilingCabinet,
    Kind::DiningTable,
    Kind::DiningChair,
    Kind::Sideboard,
    Kind::ShoeRack,
    Kind::CoatRack,
    Kind::Bench,
    Kind::SideTable,
    Kind::WallShelf,
    Kind::SingleBed,
    Kind::KitchenTable,
    Kind::CardboardBox,
];
